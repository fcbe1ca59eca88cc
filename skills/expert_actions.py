"""The scripted experts' shared pieces: the 12-d action, the grip, the way to rest, an IK reach."""

from __future__ import annotations

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.scene import ARM_REST_QPOS
from when2ask_manip.skills.ik import ik_step
from when2ask_manip.task import PrivilegedState

GRIP_CLOSE, GRIP_OPEN = 1.0, -1.0


def wrap_angle(angle: float) -> float:
    """The angle in [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def env_action(base: np.ndarray | None = None, arm: np.ndarray | None = None,
               grip: float = GRIP_OPEN, stop: bool = False) -> np.ndarray:
    """The (12,) env action: base (3), arm joint deltas (7), grip, stop."""
    a = np.zeros(12)
    if base is not None:
        a[0:3] = base
    if arm is not None:
        a[3:10] = arm
    a[10] = grip
    a[11] = 1.0 if stop else -1.0
    return a


def hold_grip(state: PrivilegedState) -> float:
    """The grip as it is: closed on a held apple, else open."""
    return GRIP_CLOSE if state.holding else GRIP_OPEN


def arm_toward_rest(env: PickPlaceEnv, state: PrivilegedState) -> np.ndarray:
    """Joint-space deltas (as actions) that bring the servo targets to the rest pose."""
    step = env.config.max_joint_delta
    return np.clip((ARM_REST_QPOS - state.arm_target) / step, -1.0, 1.0)


def reach(env: PickPlaceEnv, s: PrivilegedState, target: np.ndarray, grip: float) -> np.ndarray:
    """The action that moves the grip site toward `target` (m, world) by one IK step."""
    step = env.config.max_joint_delta
    dq = ik_step(env.arm_jacobian(), s.arm_qpos, s.ee_pos, s.ee_xmat, target, step)
    # IK is solved at the measured joints; the action moves the servo target, which leads
    # them, so aim the target at q + dq instead of adding dq to it (no overshoot).
    return env_action(arm=np.clip((s.arm_qpos + dq - s.arm_target) / step, -1.0, 1.0),
                      grip=grip)
