"""The Pick skill: its termination test, grip gate, scripted expert and training episodes, in one
place."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.sim import GRASP_RADIUS
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.definition import ArmSkill
from when2ask_manip.skills.expert_actions import (
    GRIP_CLOSE,
    GRIP_OPEN,
    arm_toward_rest,
    env_action,
    reach,
)
from when2ask_manip.skills.names import PICK_GRIP_GATES
from when2ask_manip.skills.termination import HOLDING_SENSOR, ee_at_rest
from when2ask_manip.task import PrivilegedState

if TYPE_CHECKING:
    from when2ask_manip.skills.skill_env import SkillEnv

# The learned Pick's grip gate, a rule on its own sensors beside its grip output: "hold" keeps
# the grip closed once the apple is held (Habitat's learned Pick masks the release of a held
# object the same way); "auto" also closes it where the sensed apple (sensors 11-13, apple -
# grip site) is within the grasp radius, the distance at which a closed grip holds it (as
# Habitat's auto_grasp arm action grasps on its own condition); "none" leaves the grip to the
# network.
APPLE_REL_EE_SENSORS = slice(11, 14)


def check_pick_grip_gate(gate: str) -> None:
    """A grip gate that is not one of PICK_GRIP_GATES is an error naming it and the allowed."""
    if gate not in PICK_GRIP_GATES:
        raise ValueError(f"pick_grip_gate={gate!r} is not allowed; use one of {PICK_GRIP_GATES}")


def pick_grip_gate(gate: str, sensors: np.ndarray) -> np.ndarray:
    """Whether the learned Pick's grip gate `gate` closes the grip on these sensors: sensors
    (..., 24) -> bool array (...), one decision per row."""
    check_pick_grip_gate(gate)
    sensors = np.asarray(sensors)
    closed = sensors[..., HOLDING_SENSOR] > 0.5
    if gate == "auto":
        closed |= np.linalg.norm(sensors[..., APPLE_REL_EE_SENSORS], axis=-1) < GRASP_RADIUS
    return closed & (gate != "none")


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
                return env_action(grip=GRIP_CLOSE)
            return reach(env, s, funnel_target(apple, s.ee_pos), GRIP_OPEN)
        if self._phase == "hover":
            target = apple + np.array([0.0, 0.0, HOVER_HEIGHT])
            if np.linalg.norm(target - s.ee_pos) < 0.02:
                self._phase = "descend"
            return reach(env, s, target, GRIP_OPEN)
        if self._phase == "descend":
            if _ready_to_close(s):
                self._phase, self._timer = "close", 0
            return reach(env, s, apple, GRIP_OPEN)
        if self._phase == "close":
            if self._timer > 6:
                self._phase = "hover"
            return env_action(grip=GRIP_CLOSE)
        if self._phase == "lift":
            target = s.ee_rest_pos.copy()
            target[:2] = s.ee_pos[:2]
            if s.ee_pos[2] > s.ee_rest_pos[2] - 0.05 or self._timer > 30:
                self._phase = "retract"
            return reach(env, s, target, GRIP_CLOSE)
        return env_action(arm=arm_toward_rest(env, s), grip=GRIP_CLOSE)


class Pick(ArmSkill):
    """Pick the apple off the table: done when it is held and the arm is back at rest. Training
    episodes start near the table's standing point (habitat's definitions: up to 2 m from the
    apple, the base driven too); the dense reward is the grip's distance to the apple, then
    the arm's to rest; the first grasp earns the event bonus, a drop fails."""

    name = "pick"
    option = Option.PICK
    options = (Option.PICK,)
    holding_at_start = False

    def is_done(self, option: Option, state: PrivilegedState, stop: bool) -> bool:
        return state.holding and ee_at_rest(state)

    def succeeded(self, option: Option, state: PrivilegedState, sensors: np.ndarray,
                  stop: bool, definitions: str) -> bool:
        return self.is_done(option, state, stop)

    def object_xy(self, spec) -> np.ndarray:
        return spec.apple_xy

    def standing_pose(self, spec) -> np.ndarray:
        return spec.table_approach()

    def arm_expert(self, pick_teacher: str = "phased") -> Skill:
        return PickExpert(pick_teacher == "funnel")

    def potential(self, env: SkillEnv, s: PrivilegedState) -> float:
        if not s.holding:
            return -2.0 * float(np.linalg.norm(s.apple_pos - s.ee_pos))
        return -2.0 * float(np.linalg.norm(s.ee_pos - s.ee_rest_pos))

    def judge(self, env: SkillEnv, state: PrivilegedState, obs: dict, info: dict,
              failure: bool) -> tuple[float, bool, bool]:
        bonus = 0.0
        if state.holding and not env.event:
            env.event = True
            bonus += env.config.event_bonus
        if env.was_holding and not state.holding:
            failure = True  # dropped it
        return bonus, self.is_done(Option.PICK, state, False), failure
