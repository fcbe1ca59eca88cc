"""The composed scripted experts (Reset Arm; habitat-lab's mobile Pick and Place, which drive
to their standing point first). Each skill's own expert lives with its skill
(skills/navigate.py, pick.py, place.py); skills/catalog.py gives an option's."""

from __future__ import annotations

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.scene import ARM_REST_QPOS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.expert_actions import (
    arm_toward_rest,
    env_action,
    hold_grip,
    wrap_angle,
)
from when2ask_manip.skills.navigate import NavigateExpert
from when2ask_manip.skills.pick import PickExpert
from when2ask_manip.skills.place import PlaceExpert
from when2ask_manip.skills.termination import RESET_ARM_STEPS
from when2ask_manip.task import PrivilegedState


class ResetArmExpert:
    """Reset Arm: joint-space move back to the rest pose, gripper kept as it is, bounded steps."""

    max_steps = RESET_ARM_STEPS

    def act(self, env: PickPlaceEnv) -> np.ndarray:
        state = env.privileged_state()
        return env_action(arm=arm_toward_rest(env, state), grip=hold_grip(state))

    @staticmethod
    def is_done(state: PrivilegedState) -> bool:
        return bool(np.abs(state.arm_qpos - ARM_REST_QPOS).max() < 0.05)


# Where the mobile expert hands the base back to Navigate's expert: the base this far off the
# standing point (m, rad) with the arm's work not begun (Pick: not holding; Place: holding).
MOBILE_DRIFT_POS, MOBILE_DRIFT_YAW = 0.25, 0.35


class MobileExpert(Skill):
    """habitat-lab's Pick and Place, which drive the base as well as the arm (its pick.yaml and
    place.yaml: arm_action + base_velocity): Navigate's expert to the standing point, then
    the arm's expert from there, the base still; back to driving if the base drifts off before
    the arm's work has begun (a learner being relabelled), unless `settle`: then the arm's
    expert finishes from wherever the base is, so a DAgger label never says "drive back"
    once the arm has started. funnel: Pick's arm expert is PickExpert(funnel=True)."""

    def __init__(self, option: Option, funnel: bool = False, settle: bool = False) -> None:
        if option not in (Option.PICK, Option.PLACE):
            raise ValueError(f"MobileExpert runs Pick or Place, not {option}")
        super().__init__(option)
        self._nav = NavigateExpert(Option.NAVIGATE_TABLE if option is Option.PICK
                                   else Option.NAVIGATE_SINK)
        self._arm: PickExpert | PlaceExpert = PickExpert(funnel) if option is Option.PICK \
            else PlaceExpert()
        self.settle = settle
        self.driving = True

    def reset(self, env: PickPlaceEnv) -> None:
        self._nav.reset(env)
        self._arm.reset(env)
        self.driving = True

    def replan(self, env: PickPlaceEnv) -> None:
        """Plan the drive again from where the base is (the learner may have left the path)."""
        if self.driving and not self._nav._final:
            self._nav._replan(env)

    def _drifted(self, env: PickPlaceEnv) -> bool:
        s = env.privileged_state()
        if s.holding != (self.option is Option.PLACE):
            return False  # the arm's work has begun: finish it where the base is
        goal = self._nav._goal
        return bool(np.linalg.norm(s.base_pose[:2] - goal[:2]) > MOBILE_DRIFT_POS
                    or abs(wrap_angle(s.base_pose[2] - goal[2])) > MOBILE_DRIFT_YAW)

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        if not self.driving and not self.settle and self._drifted(env):
            self.reset(env)
        if self.driving:
            a = self._nav.act(obs, env)
            if a[11] <= 0:
                return a
            self.driving = False
            self._arm.reset(env)
        return self._arm.act(obs, env)


__all__ = ["MobileExpert", "ResetArmExpert"]
