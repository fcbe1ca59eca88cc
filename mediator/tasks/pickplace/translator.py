"""The expert translator: privileged simulator state -> the planner's facts (a Python list)."""

from __future__ import annotations

import random
import zlib

import numpy as np

from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.free_phrasings import TEMPLATES, free_fact_list
from when2ask_manip.specs import TABLE_HALF, TABLE_HEIGHT
from when2ask_manip.task import SINK_REACH_RADIUS, PrivilegedState

NEAR_TABLE_DISTANCE = 1.2  # m from the base pivot to the table's footprint
REACH_DISTANCE = (0.3, 0.85)  # m, base pivot to apple (xy) that the arm covers from rest
REACH_BEARING = 0.6  # rad either side of straight ahead
ON_TABLE_TOLERANCE = 0.05  # m above resting height that still counts as "on the table"
# Under habitat-lab's skill definitions Pick and Place start up to 2 m from their object, the
# base turned towards it with normal noise of 0.5236 rad (skills/termination.py): the facts
# that hand over to them ("in reach", "near the sink") hold on that start distribution, the
# heading within two of its standard deviations.
HABITAT_REACH_DISTANCE = 2.0  # m, base pivot to the apple or the basin centre (xy)
HABITAT_REACH_BEARING = 1.047  # rad either side of straight ahead (2 x 0.5236)
NOISE_STREAM = 40  # the noisy translator's random stream: [NOISE_STREAM, episode seed]
PHRASING_STREAM = 41  # the paraphrasing translator's: (PHRASING_STREAM, episode, the facts)
# "vocabulary": the expert translator's own phrasings; the others write each fact list as a
# user's translator might, in a free_phrasings.TEMPLATES set (the planner reads them with
# --read-facts free)
TRANSLATOR_PHRASINGS = ("vocabulary", *TEMPLATES)
_NEGATION = {V.HOLDING: V.NOT_HOLDING, V.NOT_HOLDING: V.HOLDING}


def _table_distance(state: PrivilegedState) -> float:
    d = np.abs(state.base_pose[:2] - np.asarray(state.spec.table_xy)) - np.asarray(TABLE_HALF)
    return float(np.linalg.norm(np.maximum(d, 0.0)))


def translate(state: PrivilegedState, definitions: str = "benchmark") -> list[str]:
    """Facts that hold in `state`, in vocabulary order (see vocabulary.FACT_MEANINGS), with
    "in reach" and "near the sink" where the skills of `definitions` ("benchmark" or
    "habitat") start Pick and Place."""
    x, y, yaw = state.base_pose
    rel = state.apple_pos[:2] - np.array([x, y])
    dist = float(np.linalg.norm(rel))
    bearing = float((np.arctan2(rel[1], rel[0]) - yaw + np.pi) % (2 * np.pi) - np.pi)
    near_table = _table_distance(state) < NEAR_TABLE_DISTANCE
    on_table = state.apple_pos[2] < TABLE_HEIGHT + 0.04 + ON_TABLE_TOLERANCE and not state.in_sink
    to_sink = float(np.linalg.norm(state.base_pose[:2] - state.sink_center[:2]))
    if definitions == "habitat":
        in_reach = (not state.holding and on_table and dist <= HABITAT_REACH_DISTANCE
                    and abs(bearing) <= HABITAT_REACH_BEARING)
        near_table = near_table or in_reach  # "in reach" is said from beside the table
        near_sink = to_sink < HABITAT_REACH_DISTANCE
    else:
        in_reach = (not state.holding and on_table and near_table
                    and REACH_DISTANCE[0] <= dist <= REACH_DISTANCE[1]
                    and abs(bearing) <= REACH_BEARING)
        near_sink = to_sink < SINK_REACH_RADIUS
    facts = []
    if state.apple_visible:
        facts.append(V.APPLE_VISIBLE)
    if in_reach:
        facts.append(V.APPLE_IN_REACH)
    facts.append(V.HOLDING if state.holding else V.NOT_HOLDING)
    if near_table:
        facts.append(V.NEAR_TABLE)
    elif near_sink:
        facts.append(V.NEAR_SINK)
    if state.in_sink and not state.holding:
        facts.append(V.APPLE_IN_SINK)
    return facts


def noisy_facts(facts: list[str], p: float, rng: np.random.Generator) -> list[str]:
    """The paper's imperfect translator: each fact, with probability p, dropped (half the
    time) or replaced by its negation (the other half). In the vocabulary's closed world the
    negation of a fact other than holding is its absence, so those are dropped with
    probability p, and holding and its negation swap with probability p / 2."""
    out = []
    for fact in facts:
        if rng.random() >= p:
            out.append(fact)
        elif rng.random() >= 0.5 and fact in _NEGATION:
            out.append(_NEGATION[fact])
    return out


def paraphrased_facts(facts: list[str], templates: str, episode: tuple[int, ...]) -> list[str]:
    """The paraphrasing translator: `facts` worded from a free_phrasings.TEMPLATES set
    (paraphrases, absent facts said negated half the time, up to two off-task facts, one
    fact in three said twice; shuffled). The wording is drawn from the episode and the
    facts alone, so the same state reads the same within an episode, as a deterministic
    captioner writes it, and a change of wording means a change of facts."""
    key = zlib.crc32("|".join((*map(str, episode), *facts)).encode())
    rng = random.Random(PHRASING_STREAM * 2**32 + key)
    return free_fact_list(tuple(facts), rng, negate_share=0.5, off_task=rng.randrange(3),
                          redundant=rng.random() < 1 / 3, templates=templates)
