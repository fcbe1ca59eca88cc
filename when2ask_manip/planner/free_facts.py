"""Free-form Pick&Place facts onto the planner's vocabulary: paraphrases and negations read,
facts about nothing in the task dropped, a task fact it cannot read refused by name."""

from __future__ import annotations

import re
from dataclasses import dataclass

from when2ask_manip.planner.vocabulary import (
    APPLE_IN_REACH,
    APPLE_IN_SINK,
    APPLE_VISIBLE,
    FACTS,
    HOLDING,
    NEAR_SINK,
    NEAR_TABLE,
    NOT_HOLDING,
    check_fact_list,
)

# A cue word flips the clause it is in; two flip it back ("the hand is not empty").
NEGATION = re.compile(
    r"\b(?:not|no|never|nothing|none|nowhere|without|cannot|can't|isn't|aren't|wasn't|doesn't|"
    r"don't|hasn't|haven't|won't|unable|empty|empty-handed|lacks?|lacking|out of|"
    r"far(?: away)?(?: from)?|away from|unseen|invisible|unreachable|hidden|occluded|free|"
    r"beyond)\b")
CLAUSES = re.compile(r"\s*(?:[,;]|\band\b|\bbut\b|\bwhile\b|\bwhereas\b)\s*")

_APPLE = re.compile(r"\b(?:apple|fruit)\b")
_SINK = re.compile(r"\b(?:sink|basin)\b")
_TABLE = re.compile(r"\btable\b")
_GRIPPER = re.compile(r"\b(?:gripper|hands?|grip|fingers|claw|end[ -]effector)\b")
_AGENT = re.compile(r"\b(?:robot|base|it|manipulator|i|we|agent)\b")
_ENTITIES = (_APPLE, _SINK, _TABLE, _GRIPPER)

_IN_SINK = re.compile(r"\b(?:in|inside|into|within)\b(?:\s+\S+){0,2}?\s+(?:sink|basin)\b"
                      r"|\b(?:sink|basin)\s+(?:now\s+)?(?:contains|holds|has)\b")
_REACH = re.compile(
    r"\b(?:reach|reachable|unreachable|arm's length|grasp(?:ing)? (?:range|distance)|"
    r"grasp range|within grasp|close enough to (?:grasp|grab|pick|take)|"
    r"near enough to (?:grasp|grab|pick|take)|(?:can|cannot|could) (?:be )?(?:grasp|grab|pick|take)"
    r"\w*|able to (?:grasp|grab|pick|take)|pickable|graspable|"
    r"too far (?:away )?to (?:grasp|grab|pick|take|reach)|(?:can|cannot|could) get (?:to|at)|"
    r"workspace|in position to (?:grasp|grab|pick|take))\b")
_HOLD_VERB = re.compile(
    r"\b(?:holds?|holding|held|carr(?:y|ies|ying|ied)|grips?|gripping|gripped|grasps?|"
    r"grasping|grasped|has|have|having|got|clutch\w*|possess\w*)\b"
    r"|\bin (?:its |the |the robot's |his |her )?(?:hand|gripper|grip|grasp|fingers|claw)\b")
_EMPTY_HAND = re.compile(r"\b(?:nothing|anything|empty|free|no (?:object|item|thing)s?)\b")
_NEAR = re.compile(
    r"\b(?:near|nearby|by|beside|at|close|next to|in front of|arrived|reached|adjacent|"
    r"alongside|facing|stands|standing|parked|positioned|located|ahead|far from|away from|far)\b")
_VISIBLE = re.compile(
    r"\b(?:visible|invisible|view|sight|sees?|seen|saw|seeing|camera|observed?|observes|"
    r"appears?|spotted|spots?|detect\w*|image|picture|frame|unseen|hidden|occluded)\b")
# About the task's objects but nothing the planner decides on: dropped, not refused.
_IDLE = re.compile(r"\b(?:apple|fruit)\s+(?:is|looks)\s+(?:\w+\s+)?(?:red|green|yellow|ripe|"
                   r"round|fresh|shiny|small|big|large|whole)\b"
                   r"|\b(?:apple|fruit)\s+(?:is\s+|lies\s+|sits\s+|rests\s+)?on\s+the\s+table\b")


@dataclass(frozen=True)
class ReadFacts:
    """What a free-form fact list says in the vocabulary, and what it left out."""

    facts: tuple[str, ...]  # canonical facts, vocabulary order, each once
    ignored: tuple[str, ...]  # clauses about nothing the planner decides on


def plain_words(fact: str) -> str:
    """A fact lower-cased, its punctuation (but apostrophes and hyphens) spaced out, its
    contractions written out ("isn't" -> "is not", "can't" -> "cannot")."""
    text = fact.lower().replace("can't", "cannot").replace("won't", "will not")
    text = " ".join(re.sub(r"[^\w' -]", " ", text.replace("n't", " not")).split())
    return text.replace("can not", "cannot")


def _concepts(clause: str) -> set[str]:
    """The vocabulary facts a clause speaks of, negation aside."""
    found = set()
    apple, sink, table = (bool(p.search(clause)) for p in (_APPLE, _SINK, _TABLE))
    in_sink = apple and sink and bool(_IN_SINK.search(clause))
    if in_sink:
        found.add(APPLE_IN_SINK)
    reach = bool(_REACH.search(clause)) and (apple or bool(re.search(r"\bit\b", clause)))
    if reach:
        found.add(APPLE_IN_REACH)
    hand = bool(_GRIPPER.search(clause) or _HOLD_VERB.search(clause)
                or "empty-handed" in clause)
    if not reach and not in_sink and ((apple and _HOLD_VERB.search(clause))
                                      or (hand and _EMPTY_HAND.search(clause))):
        found.add(HOLDING)
    # "near the sink / table" speaks of the base unless the clause's subject is the apple.
    about_base = bool(_AGENT.search(clause)) or not apple
    if _NEAR.search(clause) and about_base:
        if table:
            found.add(NEAR_TABLE)
        if sink and not in_sink:
            found.add(NEAR_SINK)
    elif about_base and re.search(r"\b(?:table|sink|basin)\s+is\s+(?:close|near|nearby)\b",
                                  clause):
        found.add(NEAR_TABLE if table else NEAR_SINK)
    if sink and not apple and re.search(r"\b(?:sink|basin)\s+is\s+(?:still\s+)?empty\b", clause):
        found.add(APPLE_IN_SINK)  # "the sink is empty": the apple is not in it (negated)
    if apple and _VISIBLE.search(clause) and not found & {APPLE_IN_REACH, HOLDING}:
        found.add(APPLE_VISIBLE)
    return found


def _clauses(fact: str) -> list[str]:
    """A fact's clauses; a piece that names none of the task's things ("... open and empty")
    stays with the clause before it."""
    out: list[str] = []
    for piece in CLAUSES.split(fact):
        if not piece:
            continue
        if out and not any(p.search(piece) for p in _ENTITIES):
            out[-1] = f"{out[-1]} and {piece}"
        else:
            out.append(piece)
    return out


def read_free_facts(facts: list[str] | tuple[str, ...]) -> ReadFacts:
    """Maps free-form facts onto the vocabulary. A negated fact is left out (the vocabulary
    states only what holds; "not holding" is its own fact), and so is holding when nothing is
    said of it: the translator's closed world, where unstated is false. Raises ValueError
    naming the fact for one about the task that it cannot read, and for facts that
    contradict each other."""
    check_fact_list(facts)
    said: dict[str, tuple[bool, str]] = {}  # canonical fact -> (holds, the words that said so)
    ignored: list[str] = []
    for fact in facts:
        text = plain_words(fact)
        for clause in _clauses(text) or [text]:
            if clause in FACTS:  # the vocabulary itself reads as it is
                concepts, negated = {clause}, False
            else:
                concepts = _concepts(clause)
                negated = len(NEGATION.findall(clause)) % 2 == 1
            if clause == NOT_HOLDING:
                concepts, negated = {HOLDING}, True
            if not concepts:
                if _IDLE.search(clause) or not any(p.search(clause) for p in _ENTITIES):
                    ignored.append(fact)
                    continue
                raise ValueError(
                    f"cannot read the fact {fact!r}: it is about the task but says none of "
                    f"{list(FACTS)} (or their negation) in a way the reader knows; rephrase "
                    "it, or drop it")
            if negated and len(concepts) > 1:
                raise ValueError(f"cannot read the fact {fact!r}: a negation over "
                                 f"{sorted(concepts)} at once is ambiguous; say each apart")
            for concept in concepts:
                holds = not negated
                if concept in said and said[concept][0] != holds:
                    raise ValueError(f"the facts {said[concept][1]!r} and {fact!r} contradict "
                                     "each other")
                said[concept] = (holds, fact)
    holding = said.get(HOLDING, (False, ""))[0]
    out = {c for c, (holds, _) in said.items() if holds and c != HOLDING}
    out.add(HOLDING if holding else NOT_HOLDING)
    return ReadFacts(tuple(f for f in FACTS if f in out), tuple(dict.fromkeys(ignored)))


__all__ = ["ReadFacts", "plain_words", "read_free_facts"]
