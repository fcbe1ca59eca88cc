"""The Place skill: its termination test, scripted expert and training episodes, in one place."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.definition import ArmSkill
from when2ask_manip.skills.expert_actions import (
    GRIP_CLOSE,
    GRIP_OPEN,
    arm_toward_rest,
    env_action,
    reach,
)
from when2ask_manip.skills.termination import ee_at_rest
from when2ask_manip.specs import COUNTER_HEIGHT
from when2ask_manip.task import PrivilegedState

if TYPE_CHECKING:
    from when2ask_manip.skills.skill_env import SkillEnv


class PlaceExpert(Skill):
    """Carry the apple over the basin, release it, then fold the arm back to rest."""

    RELEASE_HEIGHT = 0.12  # m above the counter top for the apple's centre

    def __init__(self) -> None:
        super().__init__(Option.PLACE)

    def reset(self, env: PickPlaceEnv) -> None:
        self._phase = "carry"
        self._timer = 0

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        s = env.privileged_state()
        self._timer += 1
        if self._phase == "carry":
            if not s.holding:
                self._phase = "retract"
            else:
                apple_target = s.sink_center.copy()
                apple_target[2] = COUNTER_HEIGHT + self.RELEASE_HEIGHT
                target = s.ee_pos + (apple_target - s.apple_pos)
                if np.linalg.norm(apple_target - s.apple_pos) < 0.03:
                    self._phase, self._timer = "release", 0
                return reach(env, s, target, GRIP_CLOSE)
        if self._phase == "release":
            if self._timer > 8:
                self._phase = "retract"
            return env_action(grip=GRIP_OPEN)
        return env_action(arm=arm_toward_rest(env, s), grip=GRIP_OPEN)


class Place(ArmSkill):
    """Put the held apple into the sink: done when it is released, at rest in the basin, and
    the arm is back at rest (its success: the apple placed, Stage3, which ends the episode
    before the arm is back). Training episodes start near the sink's standing point holding
    the apple (habitat's definitions: up to 2 m from the basin, the base driven too); the
    dense reward is the apple's distance to the drop point, then the arm's to rest; a
    release into the basin earns the event bonus, an apple let go elsewhere fails."""

    name = "place"
    option = Option.PLACE
    options = (Option.PLACE,)
    holding_at_start = True

    def is_done(self, option: Option, state: PrivilegedState, stop: bool) -> bool:
        return state.placed and ee_at_rest(state)

    def succeeded(self, option: Option, state: PrivilegedState, sensors: np.ndarray,
                  stop: bool, definitions: str) -> bool:
        return state.placed

    def object_xy(self, spec) -> np.ndarray:
        return spec.sink_xy

    def standing_pose(self, spec) -> np.ndarray:
        return spec.sink_approach()

    def arm_expert(self, pick_teacher: str = "phased") -> Skill:
        return PlaceExpert()

    def potential(self, env: SkillEnv, s: PrivilegedState) -> float:
        if s.holding:
            drop = s.sink_center.copy()
            drop[2] += 0.1
            return -2.0 * float(np.linalg.norm(s.apple_pos - drop))
        return -2.0 * float(np.linalg.norm(s.ee_pos - s.ee_rest_pos)) * (not ee_at_rest(s))

    def judge(self, env: SkillEnv, state: PrivilegedState, obs: dict, info: dict,
              failure: bool) -> tuple[float, bool, bool]:
        bonus = 0.0
        if not state.holding:
            if state.in_sink and not env.event:
                env.event = True
                bonus += env.config.event_bonus
            env.released += 1
            # Let go outside the basin: once the apple has settled elsewhere it is lost.
            if not state.in_sink and env.released > 10 and \
                    np.linalg.norm(state.apple_vel) < 0.05:
                failure = True
        return bonus, self.is_done(Option.PLACE, state, False), failure
