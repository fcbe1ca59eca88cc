"""Scripted privileged-state experts: Navigate(table|sink), Pick, Place and Reset Arm."""

from __future__ import annotations

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.scene import ARM_REST_QPOS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.ik import ik_step
from when2ask_manip.skills.termination import (
    HABITAT_STOP_MARGIN,
    RESET_ARM_STEPS,
    ee_at_rest,
    nav_to_obj_succeeded,
)
from when2ask_manip.specs import COUNTER_HEIGHT, PRE_APPROACH_STANDOFF
from when2ask_manip.task import PrivilegedState

GRIP_CLOSE, GRIP_OPEN = 1.0, -1.0
FINAL_APPROACH_RADIUS = 0.3  # m from the goal pose within which Navigate drives straight in


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _action(base: np.ndarray | None = None, arm: np.ndarray | None = None,
            grip: float = GRIP_OPEN, stop: bool = False) -> np.ndarray:
    a = np.zeros(12)
    if base is not None:
        a[0:3] = base
    if arm is not None:
        a[3:10] = arm
    a[10] = grip
    a[11] = 1.0 if stop else -1.0
    return a


def _hold_grip(state: PrivilegedState) -> float:
    return GRIP_CLOSE if state.holding else GRIP_OPEN


def _arm_toward_rest(env: PickPlaceEnv, state: PrivilegedState) -> np.ndarray:
    """Joint-space deltas (as actions) that bring the servo targets to the rest pose."""
    step = env.config.max_joint_delta
    return np.clip((ARM_REST_QPOS - state.arm_target) / step, -1.0, 1.0)


class ResetArmExpert:
    """Reset Arm: joint-space move back to the rest pose, gripper kept as it is, bounded steps."""

    max_steps = RESET_ARM_STEPS

    def act(self, env: PickPlaceEnv) -> np.ndarray:
        state = env.privileged_state()
        return _action(arm=_arm_toward_rest(env, state), grip=_hold_grip(state))

    @staticmethod
    def is_done(state: PrivilegedState) -> bool:
        return bool(np.abs(state.arm_qpos - ARM_REST_QPOS).max() < 0.05)


class NavigateExpert(Skill):
    """Plans a grid path to a lining-up pose, follows it, then drives straight in and stops.

    habitat: stop as soon as habitat-lab's NavToObjSuccess holds (HABITAT_STOP_MARGIN inside
    it), the Navigate that habitat's definition asks for; habitat_share < 1: only once inside
    that share of its limits (DAgger labels a coarse learner can stop inside)."""

    def __init__(self, option: Option, habitat: bool = False,
                 habitat_share: float = 1.0) -> None:
        if option not in (Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK):
            raise ValueError(f"NavigateExpert drives to the table or the sink, not {option}")
        super().__init__(option)
        self.habitat = habitat
        self.habitat_share = habitat_share
        self._path: list[np.ndarray] = []
        self._goal = np.zeros(3)

    def _goals(self, env: PickPlaceEnv) -> tuple[np.ndarray, np.ndarray]:
        spec = env.episode_spec
        if self.option is Option.NAVIGATE_TABLE:
            return spec.table_approach(PRE_APPROACH_STANDOFF), spec.table_approach()
        return spec.sink_approach(PRE_APPROACH_STANDOFF), spec.sink_approach()

    def reset(self, env: PickPlaceEnv) -> None:
        self._plan = env.episode_spec.floor_plan()
        self._final = False
        self._replan(env)

    def _replan(self, env: PickPlaceEnv) -> None:
        pre, self._goal = self._goals(env)
        start = env.privileged_state().base_pose[:2]
        # Prefer a path with room to spare; squeeze through narrow gaps only when needed.
        path = (self._plan.shortest_path(start, pre[:2], margin=0.15)
                or self._plan.shortest_path(start, pre[:2], margin=0.03))
        # No path (boxed in): head straight for the lining-up pose and let the final stage fix it.
        self._path = list((path or [start, pre[:2]])[1:]) or [pre[:2]]
        self._progress = (start.copy(), 0)

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        a = self._drive(env)  # advances the path's bookkeeping even where it stops early
        if self.habitat and nav_to_obj_succeeded(self.option, env.privileged_state(),
                                                 margin=HABITAT_STOP_MARGIN,
                                                 share=self.habitat_share):
            a[:3], a[11] = 0.0, 1.0
        return a

    def _drive(self, env: PickPlaceEnv) -> np.ndarray:
        state = env.privileged_state()
        x, y, yaw = state.base_pose
        pos = np.array([x, y])
        grip = _hold_grip(state)
        if not self._final and np.linalg.norm(self._goal[:2] - pos) < FINAL_APPROACH_RADIUS:
            self._final = True  # already close (e.g. a learner being relabelled): go straight in
        if not self._final:
            anchor, count = self._progress
            self._progress = (anchor, count + 1)
            if count >= 40:  # stuck against something the plan did not foresee: plan again
                if np.linalg.norm(pos - anchor) < 0.1:
                    self._replan(env)
                else:
                    self._progress = (pos.copy(), 0)
            while len(self._path) > 1 and np.linalg.norm(self._path[0] - pos) < 0.12:
                self._path.pop(0)
            target = self._path[0]
            delta = target - pos
            dist = float(np.linalg.norm(delta))
            last = len(self._path) == 1
            heading = self._goal[2] if (last and dist < 0.4) or dist < 1e-6 else float(
                np.arctan2(delta[1], delta[0]))
            yaw_err = _wrap(heading - yaw)
            if last and dist < 0.04 and abs(yaw_err) < 0.06:
                self._final = True
            else:
                # Slow down while badly turned so the footprint sweeps little sideways.
                speed = min(1.0, 2.0 * dist) * max(0.2, np.cos(yaw_err)) if abs(yaw_err) < 1.2 \
                    else 0.0
                return _action(self._base_command(delta, yaw, speed, yaw_err), grip=grip)
        delta = self._goal[:2] - pos
        yaw_err = _wrap(self._goal[2] - yaw)
        dist = float(np.linalg.norm(delta))
        if dist < 0.03 and abs(yaw_err) < 0.04:
            return _action(grip=grip, stop=True)
        return _action(self._base_command(delta, yaw, min(1.0, 3.0 * dist), yaw_err), grip=grip)

    @staticmethod
    def _base_command(delta: np.ndarray, yaw: float, speed: float, yaw_err: float) -> np.ndarray:
        dist = np.linalg.norm(delta)
        direction = delta / dist if dist > 1e-9 else np.zeros(2)
        c, s = np.cos(yaw), np.sin(yaw)
        v_world = direction * speed
        forward = c * v_world[0] + s * v_world[1]
        lateral = -s * v_world[0] + c * v_world[1]
        return np.array([forward, lateral, np.clip(2.5 * yaw_err, -1.0, 1.0)])


HOVER_HEIGHT = 0.12  # m above the apple: Pick's approach point before the descent
FUNNEL_INNER, FUNNEL_OUTER = 0.01, 0.03  # m of horizontal error: descend fully / not at all


def funnel_target(apple: np.ndarray, ee: np.ndarray) -> np.ndarray:
    """Pick's reach target as a function of the current geometry alone: the apple itself when
    the gripper is lined up over it (horizontal error ≤ FUNNEL_INNER), the hover point above
    it when it is off by FUNNEL_OUTER or more, in between linearly."""
    xy = float(np.linalg.norm(apple[:2] - ee[:2]))
    share = np.clip((xy - FUNNEL_INNER) / (FUNNEL_OUTER - FUNNEL_INNER), 0.0, 1.0)
    return apple + np.array([0.0, 0.0, HOVER_HEIGHT * share])


def _ready_to_close(s: PrivilegedState) -> bool:
    """Pick closes the fingers once the apple is between them, within 1.2 cm of the grip site."""
    return bool(s.apple_in_grasp_zone and np.linalg.norm(s.apple_pos - s.ee_pos) < 0.012)


class PickExpert(Skill):
    """Hover above the apple, descend, close, lift, then fold the arm back to rest.

    funnel: reach for `funnel_target` instead of the hover-then-descend phases. The phased
    expert's hover/descend switch is memory (whether the gripper has passed within 2 cm of the
    hover point), which a learner that cuts the corner cannot see: as a DAgger teacher it then
    labels the same observation "back up" in one episode and "down" in another. The funnel
    labels depend on the state alone (a DAgger teacher; the scripted actor stays phased)."""

    def __init__(self, funnel: bool = False) -> None:
        super().__init__(Option.PICK)
        self.funnel = funnel

    def reset(self, env: PickPlaceEnv) -> None:
        self._phase = "hover"
        self._timer = 0

    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv) -> np.ndarray:
        s = env.privileged_state()
        self._timer += 1
        if s.holding and self._phase in ("hover", "descend", "close"):
            self._phase, self._timer = "lift", 0
        if not s.holding and self._phase in ("lift", "retract"):
            self._phase, self._timer = "hover", 0  # lost it: try again
        apple = s.apple_pos
        if self.funnel and self._phase in ("hover", "descend"):
            if _ready_to_close(s):
                self._phase, self._timer = "close", 0
                return _action(grip=GRIP_CLOSE)
            return self._reach(env, s, funnel_target(apple, s.ee_pos), GRIP_OPEN)
        if self._phase == "hover":
            target = apple + np.array([0.0, 0.0, HOVER_HEIGHT])
            if np.linalg.norm(target - s.ee_pos) < 0.02:
                self._phase = "descend"
            return self._reach(env, s, target, GRIP_OPEN)
        if self._phase == "descend":
            if _ready_to_close(s):
                self._phase, self._timer = "close", 0
            return self._reach(env, s, apple, GRIP_OPEN)
        if self._phase == "close":
            if self._timer > 6:
                self._phase = "hover"
            return _action(grip=GRIP_CLOSE)
        if self._phase == "lift":
            target = s.ee_rest_pos.copy()
            target[:2] = s.ee_pos[:2]
            if s.ee_pos[2] > s.ee_rest_pos[2] - 0.05 or self._timer > 30:
                self._phase = "retract"
            return self._reach(env, s, target, GRIP_CLOSE)
        return _action(arm=_arm_toward_rest(env, s), grip=GRIP_CLOSE)

    @staticmethod
    def _reach(env: PickPlaceEnv, s: PrivilegedState, target: np.ndarray,
               grip: float) -> np.ndarray:
        step = env.config.max_joint_delta
        dq = ik_step(env.arm_jacobian(), s.arm_qpos, s.ee_pos, s.ee_xmat, target, step)
        # IK is solved at the measured joints; the action moves the servo target, which leads
        # them, so aim the target at q + dq instead of adding dq to it (no overshoot).
        return _action(arm=np.clip((s.arm_qpos + dq - s.arm_target) / step, -1.0, 1.0),
                       grip=grip)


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
                return PickExpert._reach(env, s, target, GRIP_CLOSE)
        if self._phase == "release":
            if self._timer > 8:
                self._phase = "retract"
            return _action(grip=GRIP_OPEN)
        return _action(arm=_arm_toward_rest(env, s), grip=GRIP_OPEN)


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
                    or abs(_wrap(s.base_pose[2] - goal[2])) > MOBILE_DRIFT_YAW)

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


def scripted_skill(option: Option, definitions: str = "benchmark") -> Skill:
    """The privileged-state expert for an option under a skill definition ("habitat":
    Navigate stops where NavToObjSuccess first holds, Pick and Place drive the base to their
    standing point first, as habitat-lab's do)."""
    habitat = definitions == "habitat"
    if option in (Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK):
        return NavigateExpert(option, habitat)
    if habitat:
        return MobileExpert(option)
    if option is Option.PICK:
        return PickExpert()
    return PlaceExpert()


__all__ = ["MobileExpert", "NavigateExpert", "PickExpert", "PlaceExpert", "ResetArmExpert",
           "ee_at_rest", "scripted_skill"]
