"""The MiniGrid translator: what the agent has seen -> the planner's facts, and the skills
that those facts make available."""

from __future__ import annotations

import numpy as np
from minigrid.core.constants import COLOR_NAMES, COLOR_TO_IDX, OBJECT_TO_IDX

from when2ask_manip.mediator.tasks.minigrid.options import EXPLORE, KINDS
from when2ask_manip.minigrid.rooms import LockedRoomEnv

NOTHING = "observed nothing"
OBJECTS = ("key", "box", "door")  # fact order: keys, boxes, doors, then what is carried
_OBJECT_IDS = [OBJECT_TO_IDX[k] for k in OBJECTS]
# every fact translate() may write, in its order (fact_input's multi-hot is over these)
FACT_VOCABULARY = (*(f"observed {c} {k}" for k in OBJECTS for c in COLOR_NAMES),
                   *(f"carrying {c} {k}" for k in OBJECTS for c in COLOR_NAMES), NOTHING)


def translate(env: LockedRoomEnv) -> list[str]:
    """Facts in the paper's words: "observed <colour> <object>" for every key, box and door
    the agent has seen (and not since seen gone), "carrying <colour> key"; "observed nothing"
    when there is neither."""
    m = env.memory.reshape(-1, 4)
    seen = {(int(t), int(c)) for t, c in m[np.isin(m[:, 0], _OBJECT_IDS), :2]}
    facts = [f"observed {colour} {kind}" for kind in OBJECTS for colour in COLOR_NAMES
             if (OBJECT_TO_IDX[kind], COLOR_TO_IDX[colour]) in seen]
    held = env.carrying
    if held is not None:
        facts.append(f"carrying {held.color} {held.type}")
    return facts or [NOTHING]


def candidates(facts: list[str]) -> list[str]:
    """The skills the planner may answer for these facts: explore, and the skill of every
    object observed (the carried key is picked up already)."""
    out = [EXPLORE]
    for fact in facts:
        words = fact.split()
        if len(words) == 3 and words[0] == "observed" and words[2] in KINDS:
            out.append(KINDS[words[2]].format(words[1]))
    return out


def _parts(facts: list[str], verb: str, kind: str) -> list[str]:
    return [f.split()[1] for f in facts if f.startswith(verb) and f.endswith(f" {kind}")]


def expert_plan(facts: list[str]) -> str:
    """The skill a planner should answer from the facts alone (the label the planner's
    adapter is tuned on and checked against): open the door with its key; pick up the key of
    an observed door's colour (or, no door seen yet, the first key seen); open a box while no
    key is in hand; else explore."""
    doors = _parts(facts, "observed", "door")
    keys = _parts(facts, "observed", "key")
    held = _parts(facts, "carrying", "key")
    boxes = _parts(facts, "observed", "box")
    if doors and held and held[0] == doors[0]:
        return f"open the {doors[0]} door"
    if doors and doors[0] in keys:
        return f"pick up the {doors[0]} key"
    if not doors and keys and not held:
        return f"pick up the {keys[0]} key"
    if boxes and not held and not (doors and keys):
        return f"open the {boxes[0]} box"
    return EXPLORE
