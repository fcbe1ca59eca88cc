"""Task logic of Pick&Place: privileged state, the 24-d sensor vector, and the stage measures."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from when2ask_manip.camera import DEPTH_GROUPS
from when2ask_manip.scene import HEAD_CAMERA
from when2ask_manip.sim import KitchenSim
from when2ask_manip.specs import TABLE_HEIGHT, EpisodeSpec

STAGE_REWARDS = (1.0, 1.0, 5.0)  # the paper's composite stage reward
LIFT_HEIGHT = 0.03  # m above resting on the table for the apple to count as picked up
SINK_REACH_RADIUS = 1.0  # m from the basin centre (xy) within which the base is "at the sink"
PLACED_MAX_SPEED = 0.3  # m/s: an apple moving faster is still falling, not resting
FLOOR_HEIGHT = 0.1  # m: an apple centre below this has fallen to the floor
SENSOR_DIM = 24
SENSOR_NAMES = (
    *(f"arm_joint{i}" for i in range(1, 8)),  # 0-6 arm joint positions (rad)
    "ee_x", "ee_y", "ee_z",  # 7-9 end-effector position in the base frame (m)
    "is_holding",  # 10 1.0 while the apple is held
    "apple_rel_ee_x", "apple_rel_ee_y", "apple_rel_ee_z",  # 11-13 apple - ee, base frame (m)
    "goal_rel_ee_x", "goal_rel_ee_y", "goal_rel_ee_z",  # 14-16 sink goal - ee, base frame (m)
    "apple_dist", "apple_bearing",  # 17-18 apple from the base, xy distance (m), bearing (rad)
    "goal_dist", "goal_bearing",  # 19-20 sink goal from the base, likewise
    "ee_rest_dx", "ee_rest_dy", "ee_rest_dz",  # 21-23 ee - its rest position, base frame (m)
)


@dataclass(frozen=True)
class PrivilegedState:
    """Ground-truth state for experts, the translator and tests (world frame unless noted)."""

    spec: EpisodeSpec  # the episode's layout
    step: int  # control steps since reset
    base_pose: np.ndarray  # (3,) x, y, yaw of the base pivot
    arm_qpos: np.ndarray  # (7,) arm joint positions (rad)
    arm_target: np.ndarray  # (7,) current joint-position servo targets (rad)
    ee_pos: np.ndarray  # (3,) grip site position
    ee_rest_pos: np.ndarray  # (3,) where the grip site is with the arm at rest, at this base pose
    ee_xmat: np.ndarray  # (3, 3) grip site orientation
    grip_closed: bool  # last grip command was "close"
    holding: bool  # the apple is held (welded by the assist, or pinched by both pads)
    apple_pos: np.ndarray  # (3,) apple centre
    apple_vel: np.ndarray  # (3,) apple linear velocity
    apple_in_grasp_zone: bool  # apple centre within the grasp radius of the grip site
    apple_visible: bool  # apple centre inside the head camera's view and not occluded
    sink_center: np.ndarray  # (3,) centre of the basin interior box
    in_sink: bool  # apple centre inside the basin interior box
    placed: bool  # released, in the basin and at rest (the Stage3 condition)
    on_floor: bool  # apple has fallen to the floor
    stage: int  # stages completed so far (0-3)


def sensor_vector(sim: KitchenSim) -> np.ndarray:
    """The 24-d sensor observation in SENSOR_NAMES order (float32)."""
    ee, apple, goal = sim.ee_pos(), sim.apple_pos(), sim.sink_center()
    x, y, yaw = sim.base_pose()
    c, s = np.cos(yaw), np.sin(yaw)

    def rotate(v: np.ndarray) -> np.ndarray:  # world vector -> base frame
        return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])

    def polar(p: np.ndarray) -> tuple[float, float]:
        local = rotate(p - np.array([x, y, 0.0]))
        return float(np.hypot(local[0], local[1])), float(np.arctan2(local[1], local[0]))

    out = np.empty(SENSOR_DIM, dtype=np.float32)
    out[0:7] = sim.arm_qpos()
    out[7:10] = sim.to_base_frame(ee)
    out[10] = float(sim.holding)
    out[11:14] = rotate(apple - ee)
    out[14:17] = rotate(goal - ee)
    out[17:19] = polar(apple)
    out[19:21] = polar(goal)
    out[21:24] = rotate(ee - sim.ee_rest_pos())
    return out


def apple_visible(sim: KitchenSim, fovy_deg: float) -> bool:
    """Whether the apple's centre projects into the square head image with a clear line of sight."""
    m, d = sim.model, sim.data
    cam = m.camera(HEAD_CAMERA).id
    origin, rot = d.cam_xpos[cam], d.cam_xmat[cam].reshape(3, 3)
    to_apple = sim.apple_pos() - origin
    local = rot.T @ to_apple  # camera frame: looks along -z
    if local[2] >= 0:
        return False
    half = np.tan(np.radians(fovy_deg) / 2)
    if abs(local[0] / -local[2]) > half or abs(local[1] / -local[2]) > half:
        return False
    groups = np.zeros(6, dtype=np.uint8)
    groups[list(DEPTH_GROUPS)] = 1
    hit = np.array([-1], dtype=np.int32)
    mujoco.mj_ray(m, d, origin, to_apple, groups, 1, -1, hit)
    return int(hit[0]) == sim.apple_geom


class StageTracker:
    """Counts the three stages once each, in order, and pays their rewards."""

    def __init__(self) -> None:
        self.done = [False, False, False]

    @property
    def stage(self) -> int:
        return sum(self.done)

    def update(self, sim: KitchenSim) -> float:
        apple = sim.apple_pos()
        resting_z = TABLE_HEIGHT + sim.model.geom_size[sim.apple_geom][0]
        checks = (
            sim.holding and apple[2] > resting_z + LIFT_HEIGHT,
            sim.holding and np.linalg.norm(sim.base_pose()[:2] - sim.sink_center()[:2])
            < SINK_REACH_RADIUS,
            apple_placed(sim),
        )
        reward = 0.0
        for k, ok in enumerate(checks):
            if not self.done[k] and ok and (k == 0 or self.done[k - 1]):
                self.done[k] = True
                reward += STAGE_REWARDS[k]
        return reward


def apple_placed(sim: KitchenSim) -> bool:
    """Released, inside the basin, and no longer falling or rolling."""
    return (not sim.holding and sim.in_sink(sim.apple_pos())
            and bool(np.linalg.norm(sim.apple_vel()) < PLACED_MAX_SPEED))


def apple_on_floor(sim: KitchenSim) -> bool:
    return bool(sim.apple_pos()[2] < FLOOR_HEIGHT)
