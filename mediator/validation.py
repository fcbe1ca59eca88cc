"""Held-out validation during training: the argmax asking policy on a task's training episodes
that training never draws (model selection stays off the test episodes; Pick&Place's held-out
specs: tasks/pickplace/validation.py)."""

from __future__ import annotations

import copy
from collections.abc import Callable

from when2ask_manip.mediator.checkpoint import SB3AskingPolicy
from when2ask_manip.mediator.evaluate import Reset, summarize_episodes
from when2ask_manip.mediator.task_env import SkillTask

VAL_TASK_SEEDS = 100  # a task's last training seeds, held out when validation is on


def task_validation_schedule(task: SkillTask, episodes: int) -> list[Reset]:
    """A task's validation episode k: its held-out training seed k mod VAL_TASK_SEEDS (the
    last VAL_TASK_SEEDS of task.train_seeds)."""
    held_out = task.train_seeds[-VAL_TASK_SEEDS:]
    return [(int(held_out[k % len(held_out)]), None) for k in range(episodes)]


def held_in(task: SkillTask) -> SkillTask:
    """The task with its held-out validation seeds taken from the training seeds."""
    out = copy.copy(task)
    out.train_seeds = task.train_seeds[:-VAL_TASK_SEEDS]
    return out


class HeldOutValidation:
    """Calls model -> {each measure, interactions, episodes}: the policy's most likely action
    (as the authors evaluate their mediator) on the `schedule`'s held-out episodes, in an
    engine of its own built at the first call (`make_env()`: the training MDP on an engine
    whose specs or seeds include the held-out ones); the rates are its task's measures
    (Pick&Place's stages, a task's "success")."""

    def __init__(self, make_env: Callable, schedule: list[Reset]) -> None:
        self.make_env, self.schedule = make_env, schedule
        self.env = None

    def __call__(self, model) -> dict:
        if self.env is None:
            self.env = self.make_env()
        space = model.policy.observation_space
        meta = {"observation_shapes": {k: list(s.shape) for k, s in space.spaces.items()},
                "n_actions": int(model.action_space.n), "config": {}}
        policy = SB3AskingPolicy(model.policy, meta, deterministic=True)
        records = self.env.run_episodes(policy, self.schedule)
        measures = self.env.task.measures
        s = summarize_episodes(records, measures)
        return {"episodes": len(records),
                **{k: s[k if k == "success" else f"{k}_success"]["mean"] for k in measures},
                "interactions": s["interactions"]["mean"]}

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
