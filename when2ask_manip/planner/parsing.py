"""Turns free-text replies into options: case, punctuation, synonyms and extra words."""

from __future__ import annotations

import re

from when2ask_manip.options import Option

# Words that name each option's skill and its argument, as models tend to write them.
_SKILL_WORDS = {
    "navigate": ("navigate", "go", "move", "drive", "walk", "head", "travel", "approach"),
    "pick": ("pick", "grab", "grasp", "take", "lift", "pickup"),
    "place": ("place", "put", "drop", "release", "deposit", "set"),
}
_TARGET_WORDS = {
    "table": ("table", "desk", "counter top"),
    "sink": ("sink", "basin"),
}


def _find(text: str, words: tuple[str, ...]) -> int:
    """Position of the first of `words` in text as a whole word, or -1."""
    hits = [m.start() for w in words for m in [re.search(rf"\b{re.escape(w)}\b", text)] if m]
    return min(hits) if hits else -1


def parse_option(reply: str) -> Option | None:
    """The option a reply names, or None when it names none (or is empty).

    Exact option names win ("Navigate(sink)"); otherwise the first skill word decides, and
    Navigate takes its target from the nearest target word after it."""
    if not isinstance(reply, str) or not reply.strip():
        return None
    text = reply.strip().lower()
    squashed = re.sub(r"[\s_]+", "", text)
    exact = [(squashed.find(o.value.lower().replace(" ", "")), o) for o in Option]
    exact = [(pos, o) for pos, o in exact if pos >= 0]
    if exact:
        return min(exact, key=lambda t: t[0])[1]
    text = re.sub(r"[^a-z\s]", " ", text)
    found = [(p, skill) for skill, words in _SKILL_WORDS.items()
             if (p := _find(text, words)) >= 0]
    if not found:
        return None
    pos, skill = min(found)
    if skill == "pick":
        return Option.PICK
    if skill == "place":
        return Option.PLACE
    rest = text[pos:]
    targets = [(p, t) for t, words in _TARGET_WORDS.items() if (p := _find(rest, words)) >= 0]
    if not targets:
        return None
    return Option.NAVIGATE_TABLE if min(targets)[1] == "table" else Option.NAVIGATE_SINK
