"""The worker-side object of one engine lane: a MediatorCore fed by the main process."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from when2ask_manip.mediator.core import OPTIONS, MediatorCore
from when2ask_manip.mediator.env import MediatorConfig
from when2ask_manip.options import Option
from when2ask_manip.skills.executor import ExternalSkill
from when2ask_manip.skills.experts import scripted_skill

Reset = tuple[int, dict | None]  # (reset seed, reset options) of one episode


class MediatorSlot:
    """The worker-side object of one env: a MediatorCore whose learned options are
    ExternalSkill (actions from the main process), auto-reset to the episode it is given."""

    def __init__(self, config: MediatorConfig, learned: frozenset[Option]) -> None:
        skills = {o: ExternalSkill(o) if o in learned
                  else scripted_skill(o, config.skill_definitions) for o in OPTIONS}
        self.core = MediatorCore(config, skills)
        self.learned = learned
        self.busy_s = 0.0  # seconds inside decide / act / step (the stage shares' worker time)

    def reset(self, reset: Reset) -> tuple:
        seed, options = reset
        obs, info = self.core.reset(seed=seed, options=options)
        return obs, info, info["facts"], self.core.actor_obs()

    def decide(self, asked: bool, planned: Option | None, plan: dict | None,
               next_reset: Reset | None) -> tuple[str, Any]:
        """("done", transition) if the episode ended in Reset Arm, else ("obs", the
        observation the new option's first action is computed from)."""
        t0 = time.perf_counter()
        try:
            ended = self.core.decide(asked, planned, plan)
            if ended is not None:
                return "done", self._after(ended, next_reset)
            return "obs", self.core.actor_obs()
        finally:
            self.busy_s += time.perf_counter() - t0

    def act(self, action: np.ndarray | None, next_reset: Reset | None) -> tuple:
        t0 = time.perf_counter()
        try:
            return self._after(self.core.act(action), next_reset)
        finally:
            self.busy_s += time.perf_counter() - t0

    def snapshot(self) -> dict:
        return self.core.get_state()

    def restore(self, state: dict) -> tuple:
        """(facts, actor obs) of the restored state."""
        _, facts = self.core.set_state(state)
        return facts, self.core.actor_obs()

    def step(self, asked: bool, planned: Option | None, plan: dict | None,
             action: np.ndarray | None, next_reset: Reset | None) -> tuple:
        t0 = time.perf_counter()
        try:
            ended = self.core.decide(asked, planned, plan)
            if ended is not None:
                return self._after(ended, next_reset)
            return self._after(self.core.act(action), next_reset)
        finally:
            self.busy_s += time.perf_counter() - t0

    def timings(self) -> dict[str, float]:
        """Seconds this lane's worker spent on it: stepping (decide / act / step, resets at
        an episode's end included) and, within that, rendering head depth."""
        return {"busy_s": self.busy_s, "render_s": self.core.env.render_s}

    def _after(self, transition: tuple, next_reset: Reset | None) -> tuple:
        """(obs, reward, terminated, truncated, info, facts, actor obs, record, reset): at an
        episode's end `record` describes it and `reset` is the next episode's (obs, info,
        facts, actor obs). The actor obs is the latest full-size frame the skills read."""
        obs, reward, terminated, truncated, info = transition
        record = reset = None
        if terminated or truncated:
            record = self.core.record(info, terminated)
            if next_reset is not None:
                reset = self.reset(next_reset)
        return (obs, reward, terminated, truncated, info, info["facts"],
                self.core.actor_obs(), record, reset)

    def close(self) -> None:
        self.core.close()

