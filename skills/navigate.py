"""The Navigate skill (to the table or the sink): its termination and success tests, stop gate,
scripted expert and training episodes, in one place."""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.floorplan import GeodesicField
from when2ask_manip.options import Option
from when2ask_manip.skills.base import Skill
from when2ask_manip.skills.definition import SkillDefinition
from when2ask_manip.skills.expert_actions import env_action, hold_grip, wrap_angle
from when2ask_manip.skills.names import NAV_STOP_GATES, SKILL_DEFINITIONS
from when2ask_manip.skills.termination import HOLDING_SENSOR
from when2ask_manip.specs import PRE_APPROACH_STANDOFF, EpisodeSpec
from when2ask_manip.task import PrivilegedState

if TYPE_CHECKING:
    from when2ask_manip.skills.skill_env import SkillEnv

# Navigate's success is defined on what the robot senses, as Habitat's navigate-to-object: the
# target within a distance of the base and in front of it, then the stop output. The target is
# the apple for Navigate(table) (sensors 17-18: its xy distance and bearing from the base) and
# the basin for Navigate(sink) (sensors 19-20). The distances are each approach pose's own
# (table: 0.50-0.68 m to the apple, sink: 0.745 m to the basin centre) plus 0.15 m, the slack of
# the pose box that Pick's and Place's start distributions cover.
NAV_TARGET_SENSORS = {Option.NAVIGATE_TABLE: (17, 18), Option.NAVIGATE_SINK: (19, 20)}
NAV_MAX_DISTANCE = {Option.NAVIGATE_TABLE: 0.85, Option.NAVIGATE_SINK: 0.9}  # m
NAV_MAX_BEARING = 0.25  # rad: "facing it"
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
# The scripted Navigate under habitat's definitions (and its DAgger labels) stops as soon as
# NavToObjSuccess holds this far inside both limits (m and rad): any stop there is a success,
# so a policy trained on it stops as soon as it may.
HABITAT_STOP_MARGIN = 0.05

FINAL_APPROACH_RADIUS = 0.3  # m from the goal pose within which Navigate drives straight in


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
        grip = hold_grip(state)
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
            yaw_err = wrap_angle(heading - yaw)
            if last and dist < 0.04 and abs(yaw_err) < 0.06:
                self._final = True
            else:
                # Slow down while badly turned so the footprint sweeps little sideways.
                speed = min(1.0, 2.0 * dist) * max(0.2, np.cos(yaw_err)) if abs(yaw_err) < 1.2 \
                    else 0.0
                return env_action(self._base_command(delta, yaw, speed, yaw_err), grip=grip)
        delta = self._goal[:2] - pos
        yaw_err = wrap_angle(self._goal[2] - yaw)
        dist = float(np.linalg.norm(delta))
        if dist < 0.03 and abs(yaw_err) < 0.04:
            return env_action(grip=grip, stop=True)
        return env_action(self._base_command(delta, yaw, min(1.0, 3.0 * dist), yaw_err), grip=grip)

    @staticmethod
    def _base_command(delta: np.ndarray, yaw: float, speed: float, yaw_err: float) -> np.ndarray:
        dist = np.linalg.norm(delta)
        direction = delta / dist if dist > 1e-9 else np.zeros(2)
        c, s = np.cos(yaw), np.sin(yaw)
        v_world = direction * speed
        forward = c * v_world[0] + s * v_world[1]
        lateral = -s * v_world[0] + c * v_world[1]
        return np.array([forward, lateral, np.clip(2.5 * yaw_err, -1.0, 1.0)])


class Navigate(SkillDefinition):
    """Navigate(table) and Navigate(sink): drive the base to the object's standing point and
    stop there. Its termination is its own stop output; its success the sensed test (the
    benchmark's) or habitat-lab's NavToObjSuccess. Training episodes start anywhere, holding
    the apple for the sink (nav_holding_prob: the other way), or where the chain hands over
    (nav_handoff_prob); the dense reward is the geodesic distance to the standing point, the
    heading counted close to it."""

    name = "navigate"
    options = (Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK)

    def __init__(self) -> None:
        self._fields: dict[tuple[int, Option], GeodesicField] = {}

    def is_done(self, option: Option, state: PrivilegedState, stop: bool) -> bool:
        return stop

    def succeeded(self, option: Option, state: PrivilegedState, sensors: np.ndarray,
                  stop: bool, definitions: str) -> bool:
        return navigate_success(definitions, option, state, sensors, stop)

    def scripted(self, option: Option, definitions: str) -> Skill:
        return NavigateExpert(option, definitions == "habitat")

    def start(self, env: SkillEnv, obs: dict) -> tuple[Option, dict, bool]:
        c, rng = env.config, env.np_random
        option = self.options[int(rng.integers(2))]
        to_sink = option is Option.NAVIGATE_SINK
        holding = to_sink != (rng.random() < c.nav_holding_prob)
        # Drawn only when enabled, so that the default's seeded episodes stay as they were.
        # The draw happens whatever the targets, so that "sink" keeps the episodes' seeds.
        if c.nav_handoff_prob > 0 and rng.random() < c.nav_handoff_prob and (
                to_sink or c.nav_handoff_targets == "both"):
            obs = env.hand_over(Option.PICK if to_sink else Option.PLACE)
            holding = False  # no start_holding: the played option left the apple as it is
        return option, obs, holding

    def potential(self, env: SkillEnv, state: PrivilegedState) -> float:
        spec = env.env.episode_spec
        goal = env.goal_pose()
        key = (spec.index, env.option)
        if key not in self._fields:
            self._fields[key] = GeodesicField(spec.floor_plan(), goal[:2])
        dist = self._fields[key].distance(state.base_pose[:2])
        yaw = abs(wrap_angle(state.base_pose[2] - goal[2]))
        # Heading only matters close to the goal, where the base has to line up.
        return -2.0 * dist - 0.5 * yaw * max(0.0, 1.0 - dist / 0.5)

    def judge(self, env: SkillEnv, state: PrivilegedState, obs: dict, info: dict,
              failure: bool) -> tuple[float, bool, bool]:
        if not info["stop"]:
            return 0.0, False, failure
        success = navigate_success(env.config.definitions, env.option, state, obs["sensors"])
        return 0.0, success, not success

    def teacher(self, env: SkillEnv) -> Skill:
        share = env.config.stop_label_fraction or 1.0
        return NavigateExpert(env.option, env.config.definitions == "habitat", share)

    def replan(self, env: SkillEnv, teacher: Skill) -> None:
        if not teacher._final:
            teacher._replan(env.env)

    def relabel(self, env: SkillEnv, label: np.ndarray) -> np.ndarray:
        if self._extra_stop_label(env) and \
                navigate_succeeded(env.option, env.env._last_obs["sensors"]):
            label[:3], label[11] = 0.0, 1.0
        return label

    @staticmethod
    def _extra_stop_label(env: SkillEnv) -> bool:
        """Where Navigate's labels stop although the expert would drive on (the sensed test
        must hold too): well inside the success box, since the learner's control is coarser
        than the expert's final 3 cm; and, for Navigate(table), anywhere with the apple in hand
        (stop_label_in_hand)."""
        c = env.config
        if c.definitions == "habitat" or not (c.stop_label_fraction > 0 or c.stop_label_in_hand):
            return False
        state = env.env.privileged_state()
        return (c.stop_label_fraction > 0 and env.at_goal(state, c.stop_label_fraction)) or \
            (c.stop_label_in_hand and env.option is Option.NAVIGATE_TABLE and state.holding)
