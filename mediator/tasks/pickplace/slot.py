"""The worker-side object of one Pick&Place engine lane: a MediatorCore fed by the main process."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from when2ask_manip.mediator.lane_slot import LaneSlot, LaneTask, Reset
from when2ask_manip.mediator.tasks.pickplace.core import OPTIONS, MediatorCore
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, observation_space
from when2ask_manip.options import Option
from when2ask_manip.skills.catalog import scripted_skill
from when2ask_manip.skills.executor import ExternalSkill
from when2ask_manip.worker_pool import SlotFactory

__all__ = ["MediatorSlot", "Reset", "pickplace_lanes"]


class MediatorSlot(LaneSlot):
    """One Pick&Place env: a MediatorCore whose learned options are ExternalSkill (actions
    from the main process, computed from actor_obs()), auto-reset to the episode it is given."""

    def __init__(self, config: MediatorConfig, learned: frozenset[Option]) -> None:
        skills = {o: ExternalSkill(o) if o in learned
                  else scripted_skill(o, config.skill_definitions) for o in OPTIONS}
        super().__init__(MediatorCore(config, skills))
        self.learned = learned

    def actor_obs(self) -> dict[str, np.ndarray]:
        return self.core.actor_obs()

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

    def _act(self, action: np.ndarray | None) -> tuple:
        return self.core.act(action)


def pickplace_lanes(config: MediatorConfig, learned: frozenset[Option]) -> LaneTask:
    """Pick&Place as the rollout engine runs it (`learned`: the options whose actions the
    main process's batched skills compute)."""
    return LaneTask(tuple(OPTIONS), observation_space(config),
                    SlotFactory(MediatorSlot, (config, learned)), parse_option=Option)
