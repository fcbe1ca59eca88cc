"""Pick&Place is one MediatorTask subclass: the generic MDP over PickPlaceTask is MediatorEnv's
MDP, step for step, and the task's hooks give its spaces, schedule and report fields."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from when2ask_manip.engine import episode_schedule
from when2ask_manip.mediator.baselines import HardCodedMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.task import MediatorTask
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.tasks.pickplace.env import (
    MediatorConfig,
    MediatorEnv,
    observation_space,
)
from when2ask_manip.mediator.tasks.pickplace.task import STAGES, PickPlaceTask
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import correct_option


@dataclass
class _Plan:
    option: Option


def rule(facts, current):
    return _Plan(correct_option(facts))


CONFIG = MediatorConfig(penalty=0.1, depth_size=8, split="test", max_episode_steps=60)


def test_pickplace_task_hooks():
    task = PickPlaceTask()
    assert isinstance(task, MediatorTask) and task.measures == STAGES
    assert task.options == tuple(Option)
    assert task.observation_space(CONFIG) == observation_space(CONFIG)
    assert task.test_schedule(5, 3, CONFIG) == episode_schedule(5, 3, "test")
    assert task.split(CONFIG) == "test" and task.report_fields(CONFIG) == {}
    # the in-process env's episodes run on the seed they are given
    assert task.episode_seed(None, np.random.default_rng(0)) is None


def _records(env) -> tuple[dict, list[dict]]:
    try:
        assert isinstance(env.task, PickPlaceTask)
        report = evaluate(env, HardCodedMediator(), episodes=2, seed=4, progress=False)
    finally:
        env.close()
    return report, [{k: v for k, v in e.items() if not k.endswith("wall_s")}
                    for e in report["episodes"]]


def test_the_generic_mdp_over_pickplace_is_mediator_env():
    report, own = _records(MediatorEnv(rule, CONFIG))
    _, generic = _records(TaskMediatorEnv(PickPlaceTask(), rule, CONFIG))
    assert own == generic  # one MDP: the same records for the same seeds
    assert "task" not in report and report["split"] == "test"
    assert set(report["summary"]) >= {"stage1_success", "stage3_success", "interactions"}
    assert [(e["seed"], e["spec_index"]) for e in own] == [
        (s, o["spec_index"]) for s, o in episode_schedule(2, 4, "test")]
    assert all(e["interactions"] >= 1 for e in own)  # the forced first ask at least
