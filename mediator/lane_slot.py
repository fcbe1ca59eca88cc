"""The worker-side object of one engine lane over any task's core, and what the engine needs of a
task (LaneTask)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from when2ask_manip.engine import Reset

__all__ = ["LaneSlot", "LaneTask", "Reset", "ask_planner", "same_option"]


def ask_planner(planner: Callable, facts: list[str], option: Any) -> Any:
    """A planner that reads the facts and the running option (Pick&Place's)."""
    return planner(facts, option)


def same_option(value: Any) -> Any:
    """info["option"] is the option itself (a task whose options are names)."""
    return value


@dataclass(frozen=True)
class LaneTask:
    """A task as the rollout engine runs it: its options and observations, the worker-side
    object of one lane, and how its planner is asked (slot.pickplace_lanes for Pick&Place,
    task_env.task_lanes for any SkillTask: MediatorTask.lanes)."""

    options: tuple  # every option, in the order of mode "options"' actions
    observation_space: spaces.Dict
    slot: Callable[[int], LaneSlot]  # a worker_pool.SlotFactory of the task's LaneSlot
    # (planner, facts, running option) -> the planner's result (.option, .to_dict())
    plan: Callable[[Callable, list[str], Any], Any] = ask_planner
    restart_ended: bool = True  # protocol.starts_option: an ended option named again restarts
    parse_option: Callable[[Any], Any] = same_option  # info["option"] -> the option
    # the default schedule's reset seeds: episode k on train_seeds[(seed + k) mod n]; None:
    # reset seed seed + k, the episode's spec drawn from it (Pick&Place)
    train_seeds: Sequence[int] | None = None

    def episodes(self, seed: int) -> Iterator[Reset]:
        """The default (training) schedule from `seed`, endless."""
        k = 0
        while True:
            s = seed + k if self.train_seeds is None else \
                int(self.train_seeds[(seed + k) % len(self.train_seeds)])
            yield s, None
            k += 1


class LaneSlot:
    """One env of the rollout engine, in a worker: a task's core (mdp.MediatorCoreProtocol)
    fed decisions by the main process, auto-reset to the episode it is given. The main
    process asks the planner; this side counts the ask, charges eq. 1, starts the option and
    steps. Pick&Place's learned skills add a two-phase step (slot.MediatorSlot)."""

    def __init__(self, core: Any) -> None:
        self.core = core
        self.busy_s = 0.0  # seconds inside decide / act / step (the stage shares' worker time)

    def actor_obs(self) -> dict[str, np.ndarray] | None:
        """What the main process's batched skills read (None: the task's skills act here)."""
        return None

    def reset(self, reset: Reset) -> tuple:
        seed, options = reset
        obs, info = self.core.reset(seed=seed, options=options)
        return obs, info, info["facts"], self.actor_obs()

    def step(self, asked: bool, planned: Any, plan: dict | None, action: np.ndarray | None,
             next_reset: Reset | None) -> tuple:
        t0 = time.perf_counter()
        try:
            ended = self.core.decide(asked, planned, plan)
            if ended is not None:
                return self._after(ended, next_reset)
            return self._after(self._act(action), next_reset)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _act(self, action: np.ndarray | None) -> tuple:
        """The core's second half of a step (a task's own skills ignore `action`: None)."""
        return self.core.act()

    def timings(self) -> dict[str, float]:
        """Seconds this lane's worker spent stepping it (resets at an episode's end included)."""
        return {"busy_s": self.busy_s, "render_s": getattr(self.core.env, "render_s", 0.0)}

    def _after(self, transition: tuple, next_reset: Reset | None) -> tuple:
        """(obs, reward, terminated, truncated, info, facts, actor obs, record, reset): at an
        episode's end `record` describes it and `reset` is the next episode's (obs, info,
        facts, actor obs)."""
        obs, reward, terminated, truncated, info = transition
        record = reset = None
        if terminated or truncated:
            record = self.core.record(info, terminated)
            if next_reset is not None:
                reset = self.reset(next_reset)
        return (obs, reward, terminated, truncated, info, info["facts"], self.actor_obs(),
                record, reset)

    def close(self) -> None:
        self.core.close()
