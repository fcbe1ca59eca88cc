"""Replays from recorded env actions: an engine run's episode stepped again in this process ends as
its record says, with its asks; a tampered replay is caught."""

from __future__ import annotations

from dataclasses import replace

import pytest

from when2ask_manip.mediator.baselines import HardCodedMediator, RandomMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.replay import ReplayDiverged, replay_episode
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv

CONFIG = MediatorConfig(split="test", depth_size=32, max_episode_steps=300,
                        ask_on_termination=True, replay_seeds=(5,))


def _engine_records(policy, actor: str = "scripted", episodes: int = 3) -> list[dict]:
    """Episodes 4, 5, ... on the engine (as many envs, in 2 workers): seed 5 is replayed."""
    venv = VecMediatorEnv(rule_planner, CONFIG, actor=actor,
                          engine=EngineConfig(num_envs=episodes, workers=2))
    try:
        return evaluate(venv, policy, episodes, seed=4, progress=False)["episodes"]
    finally:
        venv.close()


@pytest.fixture(scope="module")
def random_records() -> list[dict]:
    return _engine_records(RandomMediator(0.2))


def test_only_the_replay_seeds_keep_their_actions(random_records):
    kept = {r["seed"]: "replay" in r for r in random_records}
    assert kept == {4: False, 5: True, 6: False}
    replay = random_records[1]["replay"]
    assert len(replay["actions"]) == random_records[1]["env_steps"]
    assert all(len(a) == 12 for a in replay["actions"])
    assert sum(n for _, n in replay["labels"]) == random_records[1]["env_steps"]
    assert len(replay["asks"]) == random_records[1]["interactions"]
    # the asks come in env-step order, each labelled as the video shows it
    steps = [at for at, _ in replay["asks"]]
    assert steps == sorted(steps) and steps[0] == 0
    assert all(label.startswith(">> ASK: ") for _, label in replay["asks"])
    assert any(label.endswith("(policy)") for _, label in replay["asks"])  # Random's own


def test_an_engine_episode_replays_to_its_record(random_records):
    record = random_records[1]
    frames = replay_episode(record, CONFIG, stride=50, hold=2)
    n = record["env_steps"]
    assert len(frames) == n // 50 + 2
    assert frames[0].ndim == 3 and frames[0].shape[2] == 3


def test_a_tampered_replay_is_caught(random_records):
    record = random_records[1]
    bad = {**record, "replay": {**record["replay"], "actions": [
        [0.0] * 12 for _ in record["replay"]["actions"]]}}  # the robot stands still
    with pytest.raises(ReplayDiverged, match="the record says"):
        replay_episode(bad, CONFIG, stride=1000, hold=1)
    with pytest.raises(ValueError, match="--replay-seeds 4"):
        replay_episode(random_records[0], CONFIG)


@pytest.mark.slow
def test_a_learned_skills_engine_episode_replays_to_its_record():
    """The learned skills batched in the main process: the replay needs no forward, so it
    ends as the engine's run did whatever the batch's rounding was."""
    records = _engine_records(HardCodedMediator(), actor="learned", episodes=2)
    record = records[1]
    assert record["stage1"]  # an episode with hand-offs to replay
    replay_episode(record, replace(CONFIG, replay_seeds=()), stride=1000, hold=1)


def test_an_ask_whose_switch_ends_the_episode_is_labelled_with_its_switch():
    """The horizon falls inside the Reset Arm before a new option: the ask still switched."""
    from when2ask_manip.mediator.tasks.pickplace.core import OPTIONS, MediatorCore
    from when2ask_manip.options import Option
    from when2ask_manip.skills.catalog import scripted_skill

    config = replace(CONFIG, max_episode_steps=11)
    core = MediatorCore(config, {o: scripted_skill(o, config.skill_definitions)
                                 for o in OPTIONS})
    try:
        core.reset(seed=5, options={"spec_index": 5})
        assert core.decide(True, Option.PICK) is None
        for _ in range(10):  # the arm leaves its rest pose
            core.act()
            assert core.decide(False, Option.PICK) is None
        out = core.decide(True, Option.NAVIGATE_TABLE)  # Reset Arm hits the horizon
        assert out is not None and out[3]  # truncated in the switch
        record = core.record(out[4], terminated=False)
    finally:
        core.close()
    assert record["end"] == "horizon" and record["options"][-1]["steps"] == 0
    assert record["replay"]["labels"][-1] == ["Reset Arm", 1]
    assert record["replay"]["asks"][-1] == [
        10, f">> ASK: {Option.PICK.value} -> {Option.NAVIGATE_TABLE.value} (policy)"]


def test_bad_replay_seeds_are_refused_by_value():
    with pytest.raises(ValueError, match=r"\[-1\] are not reset seeds"):
        MediatorConfig(replay_seeds=(3, -1))
    assert MediatorConfig(replay_seeds=[3]).replay_seeds == (3,)  # a JSON list: a tuple
