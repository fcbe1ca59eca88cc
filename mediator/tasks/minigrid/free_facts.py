"""Free-form MiniGrid facts onto the translator's words ("observed <colour> <object>",
"carrying <colour> key"): paraphrases and negations read, facts about nothing in the task
dropped, an object named without its colour refused by name."""

from __future__ import annotations

import re

from minigrid.core.constants import COLOR_NAMES

from when2ask_manip.mediator.tasks.minigrid.translator import NOTHING, OBJECTS
from when2ask_manip.planner.free_facts import plain_words
from when2ask_manip.planner.vocabulary import check_fact_list

_COLOURS = "|".join((*COLOR_NAMES, "gray"))
_THING = re.compile(rf"\b({_COLOURS})\s+(?:coloured\s+|colored\s+)?(key|box|door)(?:e?s)?\b")
_KIND = re.compile(r"\b(?:keys?|box(?:es)?|doors?)\b")
# "has" carries unless it makes a perfect tense ("has seen", "has not found").
_CARRY = re.compile(r"\b(?:carr(?:y|ies|ying|ied)|holds?|holding|held|having|got|picked up|"
                    r"in (?:its |the agent's |my )?hands?|possess\w*)\b|\bha(?:s|ve)\b(?!\s+"
                    r"(?:not\s+|never\s+|just\s+|already\s+)?(?:seen|spotted|found|noticed|"
                    r"observed|been|detected|met|come))")
_NEGATION = re.compile(r"\b(?:not|no|never|nothing|none|without|isn't|aren't|doesn't|don't|"
                       r"hasn't|haven't|empty|empty-handed|unseen|hidden)\b")
_CLAUSES = re.compile(r"\s*(?:[,;]|\band\b|\bbut\b|\bwhile\b)\s*")


def read_free_grid_facts(facts: list[str] | tuple[str, ...]) -> list[str]:
    """The translator's facts for a free-form list, in its order (keys, boxes, doors by
    colour, then what is carried; "observed nothing" when neither). A negated clause is left
    out, as the translator states only what holds; a clause naming no key, box or door is
    dropped. Raises ValueError naming a fact that names an object without its colour, a
    carried box or door, or contradicts another fact."""
    check_fact_list(facts)
    seen: dict[tuple[str, str], tuple[bool, str]] = {}
    carried: dict[str, tuple[bool, str]] = {}
    for fact in facts:
        text = plain_words(fact)
        carrying_clause = False  # "carries the red key and the blue key": both carried
        for clause in _CLAUSES.split(text):
            if not clause:
                continue
            things = [("grey" if c == "gray" else c, k) for c, k in _THING.findall(clause)]
            negated = len(_NEGATION.findall(clause)) % 2 == 1
            if not things:
                if _KIND.search(clause) and not negated:
                    raise ValueError(f"cannot read the fact {fact!r}: it names a key, box or "
                                     f"door without its colour (one of {list(COLOR_NAMES)})")
                continue  # nothing seen, nothing carried, or about something else
            carrying_clause = bool(_CARRY.search(clause)) or (
                carrying_clause and not re.search(r"\b(?:see|sees|seen|observed|spotted)\b",
                                                  clause))
            for colour, kind in things:
                if carrying_clause:
                    if kind != "key":
                        raise ValueError(f"cannot read the fact {fact!r}: the agent carries "
                                         f"keys only, not a {colour} {kind}")
                    table, key = carried, colour
                else:
                    table, key = seen, (colour, kind)
                if key in table and table[key][0] == negated:
                    raise ValueError(f"the facts {table[key][1]!r} and {fact!r} contradict "
                                     "each other")
                table[key] = (not negated, fact)
    held = [c for c, (holds, _) in carried.items() if holds]
    if len(held) > 1:
        raise ValueError(f"the facts say the agent carries {len(held)} keys ({held}); it "
                         "carries one at most")
    out = [f"observed {colour} {kind}" for kind in OBJECTS for colour in COLOR_NAMES
           if seen.get((colour, kind), (False,))[0]]
    out += [f"carrying {colour} key" for colour in held]
    return out or [NOTHING]


# The held-out free-form wordings (written 2026-12-22, after the reader; see docs/free_facts.md).
SEEN = {"key": ("a {} key lies on the floor", "the agent has spotted a {} key",
                "there is a {} key in the room"),
        "box": ("a {} box stands in the room", "the agent has found a {} box",
                "I noticed a {} box"),
        "door": ("there is a {} door in the wall", "a {} door was seen",
                 "the agent sees the {} door")}
CARRIED = ("the agent holds the {} key", "the {} key is in the agent's hand",
           "the agent picked up the {} key")
NOT_SEEN = ("there is no {} {} in view", "the agent has not seen a {} {}", "no {} {} was found")
NOTHING_SEEN = ("nothing has been observed yet", "no objects seen so far")
NOT_CARRYING = ("the agent is not carrying any key", "the agent's hands are empty")
OFF_TASK = ("the agent faces east", "walls surround the room", "the floor is dark",
            "it has taken a few steps")


def free_grid_facts(facts: list[str], rng, negations: int = 1, off_task: int = 1) -> list[str]:
    """One free-form wording of a translator fact list (`rng`: a random.Random): each fact
    paraphrased ("observed nothing" as itself, paraphrased or unsaid), `negations` objects
    it does not list said unseen (and the empty hand, if so), `off_task` other facts,
    shuffled."""
    out, listed = [], set()
    for fact in facts:
        words = fact.split()
        if fact == NOTHING:
            if rng.random() < 2 / 3:
                out.append(rng.choice(NOTHING_SEEN))
        elif words[0] == "carrying":
            out.append(rng.choice(CARRIED).format(words[1]))
        else:
            out.append(rng.choice(SEEN[words[2]]).format(words[1]))
            listed.add((words[1], words[2]))
    unlisted = [(c, k) for k in OBJECTS for c in COLOR_NAMES if (c, k) not in listed]
    for colour, kind in rng.sample(unlisted, negations):
        out.append(rng.choice(NOT_SEEN).format(colour, kind))
    if negations and not any(f.startswith("carrying") for f in facts):
        out.append(rng.choice(NOT_CARRYING))
    out += rng.sample(OFF_TASK, off_task)
    rng.shuffle(out)
    return out


__all__ = ["free_grid_facts", "read_free_grid_facts"]
