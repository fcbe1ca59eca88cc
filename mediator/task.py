"""The one task interface of the mediator (MediatorTask): what a task gives the mediator MDP, the
rollout engine and the evaluator; Pick&Place and the MiniGrid rooms are its subclasses."""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces

from when2ask_manip.engine import Reset
from when2ask_manip.mediator.lane_slot import LaneTask
from when2ask_manip.mediator.mdp import PlanFn
from when2ask_manip.mediator.protocol import TaskMediatorConfig


class MediatorTask(abc.ABC):
    """Everything task-specific the mediator needs (habitat-lab's sub-task): its options, the
    asking policy's observation, one env's core (mdp.MediatorCoreProtocol, an
    protocol.AskingCore), its lanes on the rollout engine and its test episodes. The MDP
    (task_env.TaskMediatorEnv), the engine (task_env.TaskVecEnv), the evaluator and the
    trainer's loop are the same for every task. A task whose options are TaskSkills over a
    gym env subclasses task_env.SkillTask, which writes the core; Pick&Place
    (tasks/pickplace/task.py) brings its own (the option executor with Reset Arm, snapshots
    for the oracle, learned skills batched in the main process)."""

    name: str  # e.g. "pickplace", "minigrid-colored-door-key"
    options: tuple  # every option the planner may name, in a fixed order
    # every fact its translator may write, in a fixed order: what fact_input's multi-hot is
    # over (empty: the task has none, and fact_input is refused)
    fact_vocabulary: tuple[str, ...] = ()
    # the per-episode rates its records hold (summaries, validation, tables): a task's
    # "success", or Pick&Place's three stages
    measures: tuple[str, ...] = ("success",)

    @abc.abstractmethod
    def observation_space(self, config: TaskMediatorConfig) -> spaces.Dict:
        """The asking policy's observation under `config`."""

    @abc.abstractmethod
    def make_core(self, config: TaskMediatorConfig) -> Any:
        """One env's side of the mediator MDP (mdp.MediatorCoreProtocol)."""

    @abc.abstractmethod
    def lanes(self, config: TaskMediatorConfig) -> LaneTask:
        """The task as the rollout engine runs it (its worker-side slots, the planner's call)."""

    @abc.abstractmethod
    def test_schedule(self, episodes: int, seed: int,
                      config: TaskMediatorConfig) -> list[Reset]:
        """The evaluation's episode k: (reset seed, reset options); its policy is seeded
        seed + k."""

    def plan_fn(self, planner: Callable) -> PlanFn:
        """The MDP's (facts, running option) call of this task's planner."""
        return planner

    def episode_seed(self, seed: int | None, rng: np.random.Generator) -> int | None:
        """The reset seed a single-env episode runs on (`seed`, or one the task draws with
        the env's generator where none is given, so that SB3 can auto-reset it)."""
        return seed

    def split(self, config: TaskMediatorConfig) -> str:
        """The name of the episodes an evaluation under `config` runs (its report's "split")."""
        return "test"

    def report_fields(self, config: TaskMediatorConfig) -> dict:
        """What an evaluation report adds about the task (a task's name and penalty)."""
        return {"task": self.name, "penalty": config.penalty}
