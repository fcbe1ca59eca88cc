"""The MiniGrid translator on hand-made grids, the skills its facts allow, the expert rule,
and the planner prompts' examples."""

from __future__ import annotations

import json

import pytest
from minigrid.core.world_object import Key

from when2ask_manip.mediator.tasks.minigrid.translator import (
    NOTHING,
    candidates,
    expert_plan,
    translate,
)
from when2ask_manip.minigrid.rooms import UNSEEN, LockedRoomEnv
from when2ask_manip.paths import assets_dir
from when2ask_manip.planner.choice_planner import ChoicePrompt

KEY, BOX, DOOR = 5, 7, 4
RED, BLUE, YELLOW = 0, 2, 4


@pytest.fixture
def env():
    e = LockedRoomEnv("colored-door-key")
    e.reset(seed=0)
    e.memory[:] = UNSEEN
    e.carrying = None
    return e


def test_nothing_seen(env):
    assert translate(env) == [NOTHING]
    assert candidates(translate(env)) == ["explore"]


def test_objects_seen_and_carried(env):
    env.memory[3, 3, :3] = (KEY, RED, 0)
    env.memory[5, 2, :3] = (KEY, BLUE, 0)
    env.memory[0, 4, :3] = (DOOR, BLUE, 2)
    env.memory[6, 6, :3] = (BOX, YELLOW, 0)
    assert translate(env) == ["observed blue key", "observed red key", "observed yellow box",
                              "observed blue door"]
    env.carrying = Key("purple")
    facts = translate(env)
    assert facts[-1] == "carrying purple key"
    assert candidates(facts) == ["explore", "pick up the blue key", "pick up the red key",
                                 "open the yellow box", "open the blue door"]


@pytest.mark.parametrize(("facts", "answer"), [
    (["observed nothing"], "explore"),
    (["observed red door"], "explore"),
    (["observed blue key"], "pick up the blue key"),
    (["observed blue key", "observed red key", "observed red door"], "pick up the red key"),
    (["observed blue key", "observed red door"], "explore"),
    (["observed red door", "carrying red key"], "open the red door"),
    (["observed red key", "observed red door", "carrying blue key"], "pick up the red key"),
    (["observed grey box", "observed red door"], "open the grey box"),
    (["observed grey box", "carrying red key"], "explore"),
])
def test_expert_rule(facts, answer):
    assert expert_plan(facts) == answer
    assert answer in candidates(facts)


def test_prompt_examples_agree_with_the_translator_and_rule():
    files = sorted((assets_dir() / "prompts").glob("minigrid_*.json"))
    assert len(files) == 10  # five rooms, few-shot and tuned
    for path in files:
        prompt = ChoicePrompt.load(path.stem)
        for facts, skills, answer in prompt.examples:
            assert list(skills) == candidates(list(facts)), path.name
            assert answer == expert_plan(list(facts)), path.name
        data = json.loads(path.read_text())
        assert data["instruction"]
