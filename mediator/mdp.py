"""The mediator MDP of every task: one gym env class over a task's core (one step's ask rule,
planner call and option hand-over, written once)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from when2ask_manip.mediator.protocol import (
    ASK,
    NOT_ASK,
    TaskMediatorConfig,
    asks,
    split_plan_record,
)

# What the MDP asks: (facts, the running option) -> a result with .option (and .to_dict() for
# the record). A task whose planner also takes its candidate options is wrapped by its env.
PlanFn = Callable[[list[str], Any], Any]


class MediatorCoreProtocol(Protocol):
    """One env's side of the mediator MDP, task-specific: the env, the running option, the
    frames, eq. 1's penalty (protocol.ask_penalty) and the info. mediator.core.MediatorCore
    (Pick&Place, also run by the engine's workers) and mediator.task_env.TaskCore (any
    SkillTask) are the two, each a MediatorTask's make_core."""

    env: gym.Env
    interactions: int
    steps: int

    @property
    def option(self) -> Any: ...

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict]: ...

    def facts(self) -> list[str]: ...

    def decision_info(self) -> dict: ...

    def decide(self, asked: bool, planned: Any, plan: dict | None = None) -> tuple | None: ...

    def act(self) -> tuple: ...

    def record(self, info: dict, terminated: bool) -> dict: ...

    def close(self) -> None: ...


def check_action(mode: str, action, options: Sequence) -> None:
    """Raises naming the bad action and the allowed ones."""
    if mode == "options":
        if not (isinstance(action, (int, np.integer)) and 0 <= action < len(options)):
            raise ValueError(f"action {action!r}; allowed: 0-{len(options) - 1}, the options "
                             f"{[getattr(o, 'value', o) for o in options]}")
    elif action not in (NOT_ASK, ASK):
        raise ValueError(f"action {action!r}; allowed: 0 (not ask), 1 (ask)")


class AskingMDP(gym.Env):
    """Action: 0 = keep the running option, 1 = ask the planner (asks(): forced where no
    option runs, and with ask_on_termination where its test passed). On an ask the task's
    translator describes the state and the planner answers; the core charges eq. 1 and starts
    the answer's option (protocol.starts_option). Reward: the task env's rewards minus the
    ask's penalty. In mode "options" (Pick&Place's Never) the action is the option itself
    and no planner is consulted.

    A task's env class (mediator.env.MediatorEnv, mediator.task_env.TaskMediatorEnv) only
    builds its core and spaces; the step is this one."""

    metadata = {"render_modes": []}

    def __init__(self, core: MediatorCoreProtocol, plan: PlanFn | None,
                 config: TaskMediatorConfig, options: Sequence,
                 observation_space: spaces.Dict) -> None:
        self.mode = getattr(config, "mode", "ask")
        if plan is None and self.mode == "ask":
            raise ValueError("mode 'ask' needs a planner; only mode 'options' runs without one")
        self.core, self.plan, self.config = core, plan, config
        self.options = list(options)
        self.env = core.env
        self.observation_space = observation_space
        self.action_space = spaces.Discrete(2 if self.mode == "ask" else len(self.options))
        # The last step's planner cost record (PLAN_COST_FIELDS), None if it did not ask.
        self.last_plan_cost: dict | None = None

    @property
    def option(self) -> Any:
        return self.core.option

    @property
    def interactions(self) -> int:
        return self.core.interactions

    @property
    def steps(self) -> int:
        return self.core.steps

    def episode_seed(self, seed: int | None) -> int | None:
        """The reset seed an episode runs on (a task may draw one where none is given)."""
        return seed

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.last_plan_cost = None
        return self.core.reset(seed=self.episode_seed(seed), options=options)

    def step(self, action: int):
        check_action(self.mode, action, self.options)
        if self.mode == "options":
            asked, planned, plan = False, self.options[int(action)], None
        else:
            asked = asks(self.config, action, self.core.decision_info())
            planned = plan = None
            self.last_plan_cost = None
            if asked:
                result = self.plan(self.core.facts(), self.core.option)
                planned = result.option
                plan, self.last_plan_cost = split_plan_record(result)
        ended = self.core.decide(asked, planned, plan)
        return ended if ended is not None else self.core.act()

    def record(self, info: dict, terminated: bool) -> dict:
        """What the episode that just ended achieved (evaluation's per-episode record)."""
        return self.core.record(info, terminated)

    def close(self) -> None:
        self.core.close()
