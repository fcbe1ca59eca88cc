"""What every skill's termination shares: time limits, Reset Arm's bound, the arm at rest, the
holding sensor, habitat-lab's spawn distance (each skill's own tests: skills/navigate.py,
pick.py, place.py)."""

from __future__ import annotations

import numpy as np

from when2ask_manip.options import Option
from when2ask_manip.task import PrivilegedState

EE_REST_TOLERANCE = 0.1  # m: end-effector "back at rest"
# Time limits in control steps (Habitat: navigation 300-400, pick and place 200-300).
TIME_LIMITS = {
    Option.NAVIGATE_TABLE: 400,
    Option.NAVIGATE_SINK: 400,
    Option.PICK: 300,
    Option.PLACE: 300,
}
RESET_ARM_STEPS = 40  # bound on the Reset Arm move that runs between options
HOLDING_SENSOR = 10  # sensors[10]: is-holding (0/1)
# Habitat's Pick and Place (rearrange pick.yaml / place.yaml, v0.2.4) drive the arm and the base
# (arm_action + base_velocity) and start up to spawn_max_dist_to_obj from their object, the base
# turned towards it with normal noise of base_angle_noise (std).
HABITAT_SPAWN_MAX_DISTANCE = 2.0  # m, spawn_max_dist_to_obj
HABITAT_BASE_ANGLE_NOISE = 0.523599  # rad, base_angle_noise


def ee_at_rest(state: PrivilegedState) -> bool:
    return bool(np.linalg.norm(state.ee_pos - state.ee_rest_pos) < EE_REST_TOLERANCE)
