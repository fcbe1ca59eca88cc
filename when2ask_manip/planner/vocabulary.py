"""The fact vocabulary the translator emits and the planner reads, with the correct plan for it."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from when2ask_manip.options import Option

# Canonical fact strings (what the translator emits). One place; the translator, the prompts,
# the ground truth and the tests all read these names.
APPLE_VISIBLE = "apple is visible"
APPLE_IN_REACH = "apple is within reach"
HOLDING = "robot is holding the apple"
NOT_HOLDING = "robot is not holding the apple"
NEAR_TABLE = "robot is near the table"
NEAR_SINK = "robot is near the sink"
APPLE_IN_SINK = "apple is in the sink"

FACTS = (APPLE_VISIBLE, APPLE_IN_REACH, HOLDING, NOT_HOLDING, NEAR_TABLE, NEAR_SINK, APPLE_IN_SINK)
FACT_MEANINGS = {
    APPLE_VISIBLE: "the apple's centre is in the head camera's view, not occluded",
    APPLE_IN_REACH: "the apple lies on the table within the arm's reach from where the base is",
    HOLDING: "the gripper holds the apple (always stated, as this or its negation)",
    NOT_HOLDING: "the gripper does not hold the apple",
    NEAR_TABLE: "the base is within 1.2 m of the table's edge",
    NEAR_SINK: "the base is within 1.0 m of the sink basin's centre",
    APPLE_IN_SINK: "the apple lies inside the sink basin",
}

# Paraphrases: fine-tuning reads the "train" wording and the "augment" ones (so it learns
# meanings, not strings); planner-eval asks in "train" and "heldout" wording, and no "heldout"
# phrase is ever seen in fine-tuning (a test checks), so it measures more than memorised strings.
_HAND_WRITTEN = {
    APPLE_VISIBLE: ("the camera sees the apple", "apple in view", "the apple is in sight",
                    "the apple is visible to the robot"),
    APPLE_IN_REACH: ("the arm can reach the apple", "apple reachable",
                     "the apple is within arm's length", "the robot can grasp the apple"),
    HOLDING: ("the apple is held by the robot", "robot holds the apple",
              "the apple is in the robot's hand", "the robot is carrying the apple",
              "the gripper grasps the apple"),
    NOT_HOLDING: ("the robot holds nothing", "no apple in hand", "nothing in the gripper",
                  "the robot carries nothing", "the hand is empty",
                  "the robot does not have the apple"),
    NEAR_TABLE: ("the robot stands by the table", "table is close", "the table is nearby",
                 "the robot is close to the table"),
    NEAR_SINK: ("the robot stands by the sink", "sink is close", "the sink is nearby",
                "the robot is close to the sink"),
    APPLE_IN_SINK: ("the apple lies in the sink", "apple placed in sink",
                    "the sink contains the apple", "the apple is now in the sink"),
}
# Compositional re-wordings (subject x predicate), so that tuning sees each meaning in many
# grammatical shapes (negations, possessives, prepositions) rather than a few fixed strings.
_SUBJECTS = ("the robot", "robot", "the mobile manipulator")
_GRIPPERS = ("the gripper", "the hand", "the robot's hand", "the end effector")


def _near(place: str) -> list[str]:
    return [f"{s} is {p} {place}" for s in (*_SUBJECTS, "the base")
            for p in ("near", "by", "beside", "at", "close to", "in front of")]


_COMPOSED = {
    APPLE_VISIBLE: [f"{a} {p}" for a in ("the apple", "apple") for p in (
        "is in the camera's view", "shows up in the camera image", "is seen by the camera",
        "is observed")] + [f"{s} sees the apple" for s in _SUBJECTS],
    APPLE_IN_REACH: [f"{a} {p}" for a in ("the apple", "apple") for p in (
        "is reachable", "can be reached", "is within grasping distance",
        "is near enough to pick up", "can be picked up from here")]
    + [f"{s} can reach the apple" for s in _SUBJECTS],
    HOLDING: [f"{s} {v} the apple" for s in (*_SUBJECTS, *_GRIPPERS)
              for v in ("holds", "is gripping", "has", "carries", "has grasped")]
    + [f"the apple is in {g}" for g in _GRIPPERS],
    NOT_HOLDING: [f"{g} {p}" for g in _GRIPPERS for p in (
        "holds nothing", "is empty", "is open and empty", "has nothing in it")]
    + [f"{s} {p}" for s in _SUBJECTS for p in (
        "is not holding anything", "has no apple", "carries nothing",
        "does not hold the apple", "is empty-handed")],
    NEAR_TABLE: _near("the table"),
    NEAR_SINK: _near("the sink"),
    APPLE_IN_SINK: [f"{a} {p} the sink" for a in ("the apple", "apple") for p in (
        "is within", "lies in", "sits in", "has been put in", "has been placed in",
        "rests in")],
}
AUGMENT_PHRASINGS = {f: tuple(dict.fromkeys((*_HAND_WRITTEN[f], *_COMPOSED[f])))
                     for f in _HAND_WRITTEN}
PHRASINGS = {
    "train": {f: f for f in FACTS},
    "heldout": {
        APPLE_VISIBLE: "the apple can be seen",
        APPLE_IN_REACH: "the apple is close enough to grasp",
        HOLDING: "the robot has the apple in its gripper",
        NOT_HOLDING: "the robot's gripper is empty",
        NEAR_TABLE: "the robot is next to the table",
        NEAR_SINK: "the robot is next to the sink",
        APPLE_IN_SINK: "the apple is inside the sink",
    },
    # Written on 2026-12-15, after the shipped adapter: never used to choose an augmentation
    # list, an adapter or a prompt, unlike "heldout" (whose failures earlier adapters were
    # looked at). Not in planner-eval's default; ask for it with --phrasings.
    "fresh": {
        APPLE_VISIBLE: "the apple appears in the robot's view",
        APPLE_IN_REACH: "the apple is within the robot's grasp range",
        HOLDING: "the apple is in the robot's grip",
        NOT_HOLDING: "the robot has nothing in its grip",
        NEAR_TABLE: "the robot has arrived at the table",
        NEAR_SINK: "the robot has arrived at the sink",
        APPLE_IN_SINK: "the apple is already in the sink",
    },
}
EVAL_PHRASINGS = ("train", "heldout")  # planner-eval's default (its headline accuracy)


@dataclass(frozen=True)
class Situation:
    """A consistent world situation, the facts describing it, and the option a planner must pick."""

    facts: tuple[str, ...]  # canonical facts, in vocabulary order
    answer: Option


def correct_option(facts: list[str] | tuple[str, ...]) -> Option:
    """The ground-truth plan: the next option that makes progress toward the apple in the sink."""
    facts = set(facts)
    if APPLE_IN_SINK in facts:
        return Option.PLACE  # finishing the placement (its termination test fires at once)
    if HOLDING in facts:
        return Option.PLACE if NEAR_SINK in facts else Option.NAVIGATE_SINK
    return Option.PICK if APPLE_IN_REACH in facts else Option.NAVIGATE_TABLE


def consistent_situations() -> list[Situation]:
    """Every combination of facts that can describe a real state of the task."""
    out = []
    for visible, reach, holding, place, in_sink in itertools.product(
            (False, True), (False, True), (False, True), ("table", "sink", "elsewhere"),
            (False, True)):
        if reach and (holding or in_sink or place != "table"):
            continue  # in reach means lying on the table, from beside it (the arm may hide it)
        if in_sink and (holding or place != "sink"):
            continue  # the apple only gets into the sink by being placed there
        facts = [f for f, on in ((APPLE_VISIBLE, visible), (APPLE_IN_REACH, reach),
                                 (HOLDING, holding), (NOT_HOLDING, not holding),
                                 (NEAR_TABLE, place == "table"), (NEAR_SINK, place == "sink"),
                                 (APPLE_IN_SINK, in_sink)) if on]
        out.append(Situation(tuple(facts), correct_option(facts)))
    return out


def check_fact_list(facts: object) -> None:
    """A ValueError unless `facts` is a list (or tuple) of strings, whatever the task."""
    if not isinstance(facts, (list, tuple)) or not all(isinstance(f, str) for f in facts):
        raise ValueError(f"facts must be a list of strings, got {facts!r}")


def validate_facts(facts: list[str], strict: bool = True) -> list[str]:
    """Checks facts against the vocabulary (any phrasing); strict mode rejects unknown ones."""
    check_fact_list(facts)
    known = {p for table in PHRASINGS.values() for p in table.values()}
    known |= {p for options in AUGMENT_PHRASINGS.values() for p in options}
    unknown = [f for f in facts if f not in known]
    if unknown and strict:
        raise ValueError(f"unknown fact(s) {unknown}; the vocabulary is {list(FACTS)} "
                         "(--read-facts free / --lenient reads free-form facts, "
                         "--read-facts raw sends them as written)")
    return list(facts)


def rephrase(facts: tuple[str, ...], phrasing: str) -> list[str]:
    if phrasing not in PHRASINGS:
        raise ValueError(f"unknown phrasing {phrasing!r}; allowed: {sorted(PHRASINGS)}")
    return [PHRASINGS[phrasing][f] for f in facts]
