"""Habitat-style termination tests and time limits, shared by scripted and learned skills."""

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


def ee_at_rest(state: PrivilegedState) -> bool:
    return bool(np.linalg.norm(state.ee_pos - state.ee_rest_pos) < EE_REST_TOLERANCE)


def is_option_done(option: Option, state: PrivilegedState, stop: bool) -> bool:
    """Pick: holding and arm at rest. Place: released, apple at rest in the sink, arm at rest.
    Navigate: the policy's own stop output."""
    if option is Option.PICK:
        return state.holding and ee_at_rest(state)
    if option is Option.PLACE:
        return state.placed and ee_at_rest(state)
    return stop
