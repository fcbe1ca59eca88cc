"""Differential inverse kinematics for the arm: damped least squares with a rest-pose bias."""

from __future__ import annotations

import numpy as np

from when2ask_manip.scene import ARM_REST_QPOS

DOWN = np.array([0.0, 0.0, -1.0])


def ik_step(jacobian: np.ndarray, q: np.ndarray, ee_pos: np.ndarray, ee_xmat: np.ndarray,
            target_pos: np.ndarray, max_delta: float, damping: float = 0.05,
            pos_gain: float = 0.8, rot_gain: float = 0.5, posture_gain: float = 0.05,
            max_step: float = 0.02) -> np.ndarray:
    """Joint deltas (7,) moving the grip site toward target_pos with the gripper pointing down.

    jacobian: (6, 7) [linear; angular]. The angular error only aligns the gripper's approach
    axis (its z) with straight down, leaving the wrist's roll free; the null space pulls the
    joints toward the rest pose so long reaches do not drift into odd configurations.
    """
    pos_err = pos_gain * (target_pos - ee_pos)
    speed = np.linalg.norm(pos_err)
    if speed > max_step:  # at most max_step metres of Cartesian motion asked per step
        pos_err *= max_step / speed
    rot_err = rot_gain * np.cross(ee_xmat[:, 2], DOWN)
    err = np.concatenate([pos_err, rot_err])  # (6,)
    jjt = jacobian @ jacobian.T + damping**2 * np.eye(6)
    pinv = jacobian.T @ np.linalg.inv(jjt)  # (7, 6)
    dq = pinv @ err
    null = np.eye(7) - pinv @ jacobian
    dq += null @ (posture_gain * (ARM_REST_QPOS - q))
    largest = np.abs(dq).max()
    if largest > max_delta:
        dq *= max_delta / largest
    return dq
