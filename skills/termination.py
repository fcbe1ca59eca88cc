"""Habitat-style termination tests and time limits, shared by scripted and learned skills."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from when2ask_manip.floorplan import GeodesicField
from when2ask_manip.options import Option
from when2ask_manip.sim import GRASP_RADIUS
from when2ask_manip.skills.names import NAV_STOP_GATES, PICK_GRIP_GATES, SKILL_DEFINITIONS
from when2ask_manip.specs import EpisodeSpec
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
# Navigate's success is defined on what the robot senses, as Habitat's navigate-to-object: the
# target within a distance of the base and in front of it, then the stop output. The target is
# the apple for Navigate(table) (sensors 17-18: its xy distance and bearing from the base) and
# the basin for Navigate(sink) (sensors 19-20). The distances are each approach pose's own
# (table: 0.50-0.68 m to the apple, sink: 0.745 m to the basin centre) plus 0.15 m, the slack of
# the pose box that Pick's and Place's start distributions cover.
NAV_TARGET_SENSORS = {Option.NAVIGATE_TABLE: (17, 18), Option.NAVIGATE_SINK: (19, 20)}
NAV_MAX_DISTANCE = {Option.NAVIGATE_TABLE: 0.85, Option.NAVIGATE_SINK: 0.9}  # m
NAV_MAX_BEARING = 0.25  # rad: "facing it"
HOLDING_SENSOR = 10  # sensors[10]: is-holding (0/1)
# The learned Navigate's stop gate, a rule on its own sensors beside its stop output:
# "in_hand" stops Navigate(table) when the apple, its target, is already in the gripper (the
# sensed test then holds wherever the robot is, and no sensor says where the table is);
# "halt" also stops where the sensed test holds and the policy commands the base to stay still
# (every base command under NAV_HALT_SPEED, as Habitat's learned Navigate stops on a speed
# below a threshold); "sensed" stops wherever the sensed test holds. The sensed test is taken
# NAV_GATE_MARGIN inside both limits (m and rad), so that the stop step's own motion cannot
# carry it out; "none" leaves the stop to the network.
NAV_GATE_MARGIN = 0.02
NAV_HALT_SPEED = 0.1  # share of full speed (the skill's base commands are in [-1, 1])
# The learned Pick's grip gate, a rule on its own sensors beside its grip output: "hold" keeps
# the grip closed once the apple is held (Habitat's learned Pick masks the release of a held
# object the same way); "auto" also closes it where the sensed apple (sensors 11-13, apple -
# grip site) is within the grasp radius, the distance at which a closed grip holds it (as
# Habitat's auto_grasp arm action grasps on its own condition); "none" leaves the grip to the
# network.
APPLE_REL_EE_SENSORS = slice(11, 14)


# Navigate's success as habitat-lab defines it (v0.2.4, the release of the paper's time; its
# rearrange nav_to_obj skill, habitat/config/default_structured_configs.py, unchanged on main in
# 2026): NavToPosSucc, the geodesic distance from the base to the navigation goal under
# success_distance; NavToObjSuccess, the base facing the target object within
# success_angle_dist (RotDistToGoal), and must_call_stop. Habitat's goal is the object's
# position snapped to the navmesh, the closest point the base can stand on: here the standing
# point (spec.table_approach(), spec.sink_approach()), through free space (GeodesicField). The
# object faced is where the apple was put on the table, or the basin.
HABITAT_NAV_SUCCESS_DISTANCE = 1.5  # m, NavToPosSucc.success_distance
HABITAT_NAV_SUCCESS_ANGLE = 0.261799  # rad, NavToObjSuccess.success_angle_dist
# Habitat's Pick and Place (rearrange pick.yaml / place.yaml, v0.2.4) drive the arm and the base
# (arm_action + base_velocity) and start up to spawn_max_dist_to_obj from their object, the base
# turned towards it with normal noise of base_angle_noise (std).
HABITAT_SPAWN_MAX_DISTANCE = 2.0  # m, spawn_max_dist_to_obj
HABITAT_BASE_ANGLE_NOISE = 0.523599  # rad, base_angle_noise
# The scripted Navigate under habitat's definitions (and its DAgger labels) stops as soon as
# NavToObjSuccess holds this far inside both limits (m and rad): any stop there is a success,
# so a policy trained on it stops as soon as it may.
HABITAT_STOP_MARGIN = 0.05


@lru_cache(maxsize=256)
def _standing_field(spec: EpisodeSpec, option: Option) -> GeodesicField:
    goal = spec.table_approach() if option is Option.NAVIGATE_TABLE else spec.sink_approach()
    return GeodesicField(spec.floor_plan(), goal[:2])


def nav_to_obj_measures(option: Option, state: PrivilegedState) -> tuple[float, float]:
    """habitat-lab's DistToGoal and RotDistToGoal for a Navigate option: the geodesic distance
    (m) from the base to the standing point, and the angle (rad) between the base's heading
    and the direction to the object (the apple's place on the table, or the basin)."""
    if option not in NAV_TARGET_SENSORS:
        raise ValueError(f"option={option!r} is not a Navigate option; allowed: "
                         f"{[o.value for o in NAV_TARGET_SENSORS]}")
    spec = state.spec
    x, y, yaw = state.base_pose
    dist = _standing_field(spec, option).distance(np.array([x, y]))
    target = spec.apple_xy if option is Option.NAVIGATE_TABLE else spec.sink_xy
    bearing = np.arctan2(target[1] - y, target[0] - x) - yaw
    return float(dist), abs(float((bearing + np.pi) % (2 * np.pi) - np.pi))


def nav_to_obj_succeeded(option: Option, state: PrivilegedState, stop: bool = True,
                         margin: float = 0.0, share: float = 1.0) -> bool:
    """habitat-lab's NavToObjSuccess: stopped within HABITAT_NAV_SUCCESS_DISTANCE of the
    standing point, facing the object within HABITAT_NAV_SUCCESS_ANGLE (both limits scaled
    by `share`, then `margin` inside them, m and rad: where labels may stop)."""
    dist, angle = nav_to_obj_measures(option, state)
    return bool(stop and dist < share * HABITAT_NAV_SUCCESS_DISTANCE - margin
                and angle < share * HABITAT_NAV_SUCCESS_ANGLE - margin)


def navigate_success(definitions: str, option: Option, state: PrivilegedState,
                     sensors: np.ndarray, stop: bool = True, margin: float = 0.0) -> bool:
    """Navigate's success under the skill definitions (SKILL_DEFINITIONS): habitat-lab's
    NavToObjSuccess, or the benchmark's sensed test."""
    if definitions == "habitat":
        return nav_to_obj_succeeded(option, state, stop, margin)
    if definitions != "benchmark":
        raise ValueError(f"definitions={definitions!r} is not allowed; use one of "
                         f"{SKILL_DEFINITIONS}")
    return navigate_succeeded(option, sensors, stop, margin)


def ee_at_rest(state: PrivilegedState) -> bool:
    return bool(np.linalg.norm(state.ee_pos - state.ee_rest_pos) < EE_REST_TOLERANCE)


def navigate_succeeded(option: Option, sensors: np.ndarray, stop: bool = True,
                       margin: float = 0.0) -> bool:
    """Navigate's success test on the 24-d sensors: stopped with the target near and ahead
    (`margin` inside both limits, m and rad: the stop gate's form of the test)."""
    if option not in NAV_TARGET_SENSORS:
        raise ValueError(f"option={option!r} is not a Navigate option; allowed: "
                         f"{[o.value for o in NAV_TARGET_SENSORS]}")
    i_dist, i_bearing = NAV_TARGET_SENSORS[option]
    return bool(stop and sensors[i_dist] < NAV_MAX_DISTANCE[option] - margin
                and abs(sensors[i_bearing]) < NAV_MAX_BEARING - margin)


def check_nav_stop_gate(gate: str) -> None:
    """A stop gate that is not one of NAV_STOP_GATES is an error naming it and the allowed."""
    if gate not in NAV_STOP_GATES:
        raise ValueError(f"nav_stop_gate={gate!r} is not allowed; use one of {NAV_STOP_GATES}")


def navigate_gate(gate: str, option: Option, sensors: np.ndarray,
                  base_command: np.ndarray | None = None) -> bool:
    """Whether the learned Navigate's stop gate `gate` stops it on these sensors, given the
    base command (forward, lateral, yaw rate in [-1, 1]) the policy gives there ("halt")."""
    check_nav_stop_gate(gate)
    if gate == "none" or not navigate_succeeded(option, sensors, margin=NAV_GATE_MARGIN):
        return False
    in_hand = option is Option.NAVIGATE_TABLE and sensors[HOLDING_SENSOR] > 0.5
    if gate == "halt" and not in_hand:
        if base_command is None:
            raise ValueError("the 'halt' gate needs the policy's base command")
        return bool(np.abs(base_command).max() < NAV_HALT_SPEED)
    return gate == "sensed" or in_hand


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


def option_succeeded(option: Option, state: PrivilegedState, sensors: np.ndarray,
                     stop: bool, definitions: str = "benchmark") -> bool:
    """Whether an option reached its sub-goal, when it terminated or the episode ended:
    Navigate's success test under `definitions` (its termination is only the stop output), Pick's
    termination test (holding, arm at rest), Place's apple placed (the episode ends there, on
    Stage3, before the arm is back at rest)."""
    if option in NAV_TARGET_SENSORS:
        return navigate_success(definitions, option, state, sensors, stop)
    if option is Option.PLACE:
        return state.placed
    return is_option_done(option, state, stop)


def is_option_done(option: Option, state: PrivilegedState, stop: bool) -> bool:
    """Pick: holding and arm at rest. Place: released, apple at rest in the sink, arm at rest.
    Navigate: the policy's own stop output."""
    if option is Option.PICK:
        return state.holding and ee_at_rest(state)
    if option is Option.PLACE:
        return state.placed and ee_at_rest(state)
    return stop
