"""planner-eval's free-form sets: every consistent situation written as a user's translator
might (paraphrases, negations, redundant and off-task facts, any order).

Each set was written on 2026-12-22 after the reader (free_facts.py) had been mended on the sets
before it, disjoint from them and from its unit test's sentences; its first run is the reader's
held-out figure on it (docs/free_facts.md)."""

from __future__ import annotations

import random

from when2ask_manip.planner import vocabulary as V

POSITIVE = {
    V.APPLE_VISIBLE: ("the apple shows in the camera feed", "I can see the apple",
                    "an apple is in the field of view", "the apple was detected by the camera"),
    V.APPLE_IN_REACH: ("the apple is reachable from where the robot stands",
                     "the robot could grab the apple from here",
                     "the apple lies within the arm's reach",
                     "the apple is close enough to pick up",
                     "the arm is able to grasp the apple"),
    V.HOLDING: ("the robot's gripper is holding the apple", "the apple is held in the gripper",
              "the robot has picked the apple up and holds it", "the robot is carrying the apple",
              "the gripper has the apple"),
    V.NOT_HOLDING: ("the gripper is empty", "the robot is holding nothing",
                  "there is nothing in the robot's hand", "the robot's hand is free"),
    V.NEAR_TABLE: ("the robot is standing next to the table", "the base is parked by the table",
                 "the table is right in front of the robot", "the robot has reached the table"),
    V.NEAR_SINK: ("the robot is standing next to the sink", "the base is parked by the sink",
                "the sink is right in front of the robot", "the robot has reached the sink"),
    V.APPLE_IN_SINK: ("the apple has been dropped into the sink", "the apple is lying in the basin",
                    "the sink now holds the apple", "the apple ended up inside the sink"),
}
NEGATED = {
    V.APPLE_VISIBLE: ("the apple is not visible", "the camera does not see the apple",
                    "no apple is in view", "the apple is out of sight"),
    V.APPLE_IN_REACH: ("the apple is out of reach", "the arm cannot reach the apple",
                     "the apple is not within reach",
                     "the robot is too far away to grab the apple"),
    V.HOLDING: ("the robot is not holding the apple", "the apple is not in the gripper",
              "the robot doesn't have the apple"),
    V.NEAR_TABLE: ("the robot is not near the table", "the robot is far from the table",
                 "the table is not close by", "the base is away from the table"),
    V.NEAR_SINK: ("the robot is not near the sink", "the robot is far from the sink",
                "the sink is not close by", "the base is away from the sink"),
    V.APPLE_IN_SINK: ("the apple is not in the sink", "the sink is empty",
                    "the apple has not been placed in the sink yet"),
}
# Written after the reader was mended on the set above (its two refused wordings), and run
# once: the figure of a set the reader has never been changed for.
FRESH_POSITIVE = {
    V.APPLE_VISIBLE: ("the apple is in the picture", "the head camera spots the apple",
                    "the apple can be made out in the depth image"),
    V.APPLE_IN_REACH: ("the apple is within arm's reach", "the robot is able to pick the apple up",
                     "the apple is near enough to grab"),
    V.HOLDING: ("the robot holds the apple in its gripper", "the apple is gripped by the robot",
              "the robot has grasped the apple"),
    V.NOT_HOLDING: ("the robot's hands are empty", "the gripper holds nothing at the moment",
                  "nothing is being carried"),
    V.NEAR_TABLE: ("the robot is beside the table", "the robot is close to the table now",
                 "the base stands at the table"),
    V.NEAR_SINK: ("the robot is beside the sink", "the robot is close to the sink now",
                "the base stands at the sink"),
    V.APPLE_IN_SINK: ("the apple is resting in the sink", "the apple was put into the basin",
                    "the basin contains the apple"),
}
FRESH_NEGATED = {
    V.APPLE_VISIBLE: ("the camera can't see the apple", "the apple is hidden from view",
                    "the apple isn't in the picture"),
    V.APPLE_IN_REACH: ("the apple is unreachable from here", "the arm can't get to the apple",
                     "the apple isn't close enough to grab"),
    V.HOLDING: ("the robot isn't holding the apple", "the apple is not in the robot's hand",
              "the robot has not picked up the apple"),
    V.NEAR_TABLE: ("the robot isn't at the table", "the table is far away",
                 "the robot is nowhere near the table"),
    V.NEAR_SINK: ("the robot isn't at the sink", "the sink is far away",
                "the robot is nowhere near the sink"),
    V.APPLE_IN_SINK: ("the apple isn't in the basin", "there is no apple in the sink",
                    "the sink is still empty"),
}
FRESH_OFF_TASK = ("the radio is playing", "a towel hangs by the oven", "the window is open",
                  "the clock shows noon")
# Written after the reader was mended on both sets above, in a captioner's style, and run
# once: the reader's figure on text it was never changed for.
CAPTION_POSITIVE = {
    V.APPLE_VISIBLE: ("a red apple is visible in the frame", "the image shows an apple",
                    "apple detected ahead"),
    V.APPLE_IN_REACH: ("the apple is within the arm's workspace", "apple within reach of the arm",
                     "the robot is in position to grasp the apple"),
    V.HOLDING: ("the apple is grasped", "robot gripper holding an apple",
              "the robot has the apple in hand"),
    V.NOT_HOLDING: ("gripper empty", "the robot is not carrying anything",
                  "no object in the gripper"),
    V.NEAR_TABLE: ("robot positioned near the table", "the table is directly ahead of the robot",
                 "robot located beside the dining table"),
    V.NEAR_SINK: ("robot positioned near the sink", "the sink is directly ahead of the robot",
                "robot located beside the kitchen sink"),
    V.APPLE_IN_SINK: ("an apple sits inside the sink basin", "apple in sink",
                    "the apple has landed in the sink"),
}
CAPTION_NEGATED = {
    V.APPLE_VISIBLE: ("no apple visible", "the apple is not in the frame",
                    "the image does not show the apple"),
    V.APPLE_IN_REACH: ("apple not within reach", "the apple is beyond the arm's reach",
                     "the robot cannot grasp the apple from here"),
    V.HOLDING: ("the apple is not grasped", "robot gripper not holding the apple",
              "the robot does not have the apple in hand"),
    V.NEAR_TABLE: ("robot not near the table", "the table is far from the robot",
                 "robot located away from the table"),
    V.NEAR_SINK: ("robot not near the sink", "the sink is far from the robot",
                "robot located away from the sink"),
    V.APPLE_IN_SINK: ("no apple in the sink", "the sink basin is empty",
                    "the apple is not inside the sink"),
}
CAPTION_OFF_TASK = ("a chair stands in the corner", "sunlight through the window",
                    "a plant on the windowsill", "the cabinet doors are closed")
TEMPLATES = {"free": (POSITIVE, NEGATED, None), "free_fresh": (FRESH_POSITIVE, FRESH_NEGATED,
                                                                 FRESH_OFF_TASK),
             "free_caption": (CAPTION_POSITIVE, CAPTION_NEGATED, CAPTION_OFF_TASK)}
OFF_TASK = ("the kitchen lights are on", "a cup stands on the shelf", "the floor is clean",
            "the battery is at 80 percent", "it is daytime", "the door of the room is closed")
VARIANTS = 20  # fact lists per situation: 16 situations x 20 = 320


def free_fact_list(facts: tuple[str, ...], rng: random.Random, negate_share: float,
                   off_task: int, redundant: bool, templates: str = "free") -> list[str]:
    """One free-form wording of a canonical fact list: each fact paraphrased ("not holding"
    as itself, as holding negated, or left unsaid), each absent fact said negated with
    probability `negate_share`, `off_task` facts about other things, one fact said twice if
    `redundant`; shuffled. `templates`: a key of TEMPLATES."""
    positive, negated, others = TEMPLATES[templates]
    others = others or OFF_TASK
    out = []
    for fact in facts:
        if fact == V.NOT_HOLDING:
            how = rng.randrange(3)
            if how < 2:
                out.append(rng.choice(positive[V.NOT_HOLDING] if how == 0 else negated[V.HOLDING]))
        else:
            out.append(rng.choice(positive[fact]))
    absent = [f for f in V.FACTS if f not in facts and f not in (V.HOLDING, V.NOT_HOLDING)]
    out += [rng.choice(negated[f]) for f in absent if rng.random() < negate_share]
    if redundant:
        said = [f for f in facts if f != V.NOT_HOLDING]
        if said:
            fact = rng.choice(said)
            out.append(rng.choice([p for p in positive[fact] if p not in out] or positive[fact]))
    out += rng.sample(others, off_task)
    rng.shuffle(out)
    return out


def free_queries(seed: int = 0, variants: int = VARIANTS, templates: str = "free"
                 ) -> list[tuple[list[str], object]]:
    """(free-form facts, the right option) for every consistent situation, `variants` each:
    negation shares 0, 0.5 and 1 and 0-2 off-task facts in turn, every third redundant."""
    rng = random.Random(seed)
    out = []
    for situation in V.consistent_situations():
        for v in range(variants):
            facts = free_fact_list(situation.facts, rng, negate_share=(0.0, 0.5, 1.0)[v % 3],
                                   off_task=v % 3 if v % 2 else (v // 2) % 3,
                                   redundant=v % 3 == 0, templates=templates)
            out.append((facts, V.correct_option(situation.facts)))
    return out


__all__ = ["NEGATED", "OFF_TASK", "POSITIVE", "TEMPLATES", "free_fact_list", "free_queries"]
