"""The lean MuJoCo runtime: applies 12-d actions, steps physics, runs the grasp assist."""

from __future__ import annotations

import mujoco
import numpy as np

from when2ask_manip import scene
from when2ask_manip.config import PickPlaceConfig
from when2ask_manip.specs import TABLE_HEIGHT, EpisodeSpec

ACTION_DIM = 12
FURNITURE_PARK_Z = -5.0  # unused furniture waits below the floor
GRASP_RADIUS = 0.035  # m, apple centre to grip site distance at which closed fingers hold it
_SIM_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                 mujoco.mjtWarning.mjWARN_BADQVEL)
# What a saved state holds: everything mj_step integrates (positions, velocities, actuator
# state, controls, the solver's warm start, the grasp weld's activation, time).
_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def _wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


class KitchenSim:
    """Owns one MjModel/MjData pair; everything that writes physics state lives here."""

    def __init__(self, config: PickPlaceConfig) -> None:
        self.config = config
        self.model = scene.build_model(config.physics_timestep, config.head_camera_fovy,
                                       config.head_camera_pitch)
        self.data = mujoco.MjData(self.model)
        m = self.model
        jnt = lambda n: m.joint(n).id  # noqa: E731
        self._arm_qadr = np.array([m.jnt_qposadr[jnt(n)] for n in scene.ARM_JOINTS])
        self._arm_dadr = np.array([m.jnt_dofadr[jnt(n)] for n in scene.ARM_JOINTS])
        self._base_qadr = np.array([m.jnt_qposadr[jnt(n)] for n in scene.BASE_JOINTS])
        self._base_dadr = np.array([m.jnt_dofadr[jnt(n)] for n in scene.BASE_JOINTS])
        self._torso_qadr = m.jnt_qposadr[jnt(scene.TORSO_JOINT)]
        self._finger_qadr = np.array([m.jnt_qposadr[jnt(n)] for n in scene.FINGER_JOINTS])
        act = lambda n: m.actuator(n).id  # noqa: E731
        self._arm_act = np.array([act(n) for n in scene.ARM_ACTUATORS])
        self._base_act = np.array([act(n) for n in scene.BASE_ACTUATORS])
        self._torso_act = act(scene.TORSO_ACTUATOR)
        self._finger_act = np.array([act(n) for n in scene.FINGER_ACTUATORS])
        self._finger_open = np.array([m.actuator_ctrlrange[a, 1] if i == 0 else
                                      m.actuator_ctrlrange[a, 0]
                                      for i, a in enumerate(self._finger_act)])
        self._arm_range = m.jnt_range[[jnt(n) for n in scene.ARM_JOINTS]].copy()
        # The yaw joint's offset in the base body: the base turns about this point, which is
        # also the centre of its footprint, so it is what "base position" means everywhere.
        self._yaw_pivot = m.jnt_pos[jnt(scene.BASE_JOINTS[2])][:2].copy()
        self.grip_site = m.site(scene.GRIP_SITE).id
        self.eef_body = m.body(scene.EEF_BODY).id
        self.apple_body = m.body("apple").id
        self._apple_qadr = m.jnt_qposadr[jnt("apple_joint")]
        self._apple_dadr = m.jnt_dofadr[jnt("apple_joint")]
        self.apple_geom = m.geom("apple_geom").id
        self.sink_site = m.site("sink_interior").id
        self._weld = m.equality(scene.GRASP_WELD).id
        self._pad_geoms = {m.geom(n).id for n in scene.FINGER_PAD_GEOMS}
        self._pad_bodies = {m.geom_bodyid[g] for g in self._pad_geoms}
        self._layout_bodies = [m.body(n).id for n in ("table", "counter", "furniture0",
                                                      "furniture1", "furniture2")]
        self.arm_target = scene.ARM_REST_QPOS.copy()
        self.grip_closed = False
        self.holding = False
        self._rest_ee_base = self._rest_ee_in_base()
        # The integration state before the last physics substep: after mj_step the positions'
        # derived quantities (body and site poses, contacts) are those of that state, which a
        # restored state must reproduce for the same readings and renders (get_state).
        self._state_size = mujoco.mj_stateSize(self.model, _STATE_SPEC)
        self._lag_state = np.zeros(self._state_size)

    # ----------------------------------------------------------------------------- episode setup
    def reset(self, spec: EpisodeSpec, base_pose: np.ndarray) -> None:
        """Lays out the spec, puts the robot at base_pose (x, y, yaw) with the arm at rest."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.lay_out(spec)
        apple_xy = spec.apple_xy
        d.qpos[self._apple_qadr:self._apple_qadr + 7] = (
            apple_xy[0], apple_xy[1], TABLE_HEIGHT + m.geom_size[self.apple_geom][0] + 1e-3,
            1.0, 0.0, 0.0, 0.0)
        self.set_base_pose(base_pose)
        d.qpos[self._torso_qadr] = scene.TORSO_HEIGHT
        d.qpos[self._arm_qadr] = scene.ARM_REST_QPOS
        d.qpos[self._finger_qadr] = self._finger_open
        self.arm_target = scene.ARM_REST_QPOS.copy()
        self.grip_closed = False
        self._release()
        d.ctrl[:] = 0.0
        d.ctrl[self._arm_act] = self.arm_target
        d.ctrl[self._torso_act] = scene.TORSO_HEIGHT
        d.ctrl[self._finger_act] = self._finger_open
        self.forward()

    def lay_out(self, spec: EpisodeSpec) -> None:
        """Places the spec's table, counter and furniture (model body poses)."""
        m = self.model
        table, counter, *furniture = self._layout_bodies
        m.body_pos[table] = (*spec.table_xy, 0.0)
        m.body_pos[counter] = (m.body_pos[counter][0], spec.counter_y, 0.0)
        for body, pose in zip(furniture, spec.furniture, strict=False):
            if pose is None:
                m.body_pos[body] = (0.0, 0.0, FURNITURE_PARK_Z)
                m.body_quat[body] = (1.0, 0.0, 0.0, 0.0)
            else:
                m.body_pos[body] = (pose[0], pose[1], 0.0)
                m.body_quat[body] = (np.cos(pose[2] / 2), 0.0, 0.0, np.sin(pose[2] / 2))

    def forward(self) -> None:
        """mj_forward after a direct state write (reset, teleport): derived quantities are
        those of the current state, which is then also the "before the last substep" one."""
        mujoco.mj_forward(self.model, self.data)
        mujoco.mj_getState(self.model, self.data, self._lag_state, _STATE_SPEC)

    def get_state(self) -> dict:
        """Everything the next steps depend on, as plain arrays (picklable): set_state on a
        KitchenSim of the same scene, laid out for the same spec, replays the same steps."""
        state = np.zeros(self._state_size)
        mujoco.mj_getState(self.model, self.data, state, _STATE_SPEC)
        return {"physics": state, "lag": self._lag_state.copy(),
                "weld": self.model.eq_data[self._weld].copy(),
                "arm_target": self.arm_target.copy(), "grip_closed": self.grip_closed,
                "holding": self.holding}

    def set_state(self, state: dict) -> None:
        """Restores get_state's dict (the layout must already be the spec's: lay_out)."""
        m, d = self.model, self.data
        # Derived quantities from the state before the last substep, as after mj_step ...
        mujoco.mj_setState(m, d, state["lag"], _STATE_SPEC)
        mujoco.mj_forward(m, d)
        # ... and the integration state itself.
        mujoco.mj_setState(m, d, state["physics"], _STATE_SPEC)
        self._lag_state[:] = state["lag"]
        m.eq_data[self._weld] = state["weld"]
        self.arm_target = state["arm_target"].copy()
        self.grip_closed, self.holding = bool(state["grip_closed"]), bool(state["holding"])

    def set_base_pose(self, pose: np.ndarray) -> None:
        """Writes base joint positions so the pivot sits at (x, y) with heading yaw."""
        x, y, yaw = pose
        # body origin = q_xy + pivot - R(yaw) pivot, so the pivot's world position is q_xy + pivot
        self.data.qpos[self._base_qadr] = (x - self._yaw_pivot[0], y - self._yaw_pivot[1], yaw)
        self.data.qvel[self._base_dadr] = 0.0

    # ------------------------------------------------------------------------------------ stepping
    def step(self, action: np.ndarray) -> str | None:
        """Applies one clipped 12-d action for one control period; returns a sim error or None."""
        c, m, d = self.config, self.model, self.data
        yaw = d.qpos[self._base_qadr[2]]
        cy, sy = np.cos(yaw), np.sin(yaw)
        vf, vl = action[0] * c.max_base_speed, action[1] * c.max_base_speed
        # The slide joints move in the world frame; the action is in the base frame.
        d.ctrl[self._base_act] = (cy * vf - sy * vl, sy * vf + cy * vl, action[2] * c.max_yaw_rate)
        q = d.qpos[self._arm_qadr]
        # The target accumulates deltas but stays near the measured joints, so a blocked arm
        # does not wind up a large jump for later.
        target = self.arm_target + action[3:10] * c.max_joint_delta
        target = np.clip(target, q - 4 * c.max_joint_delta, q + 4 * c.max_joint_delta)
        self.arm_target = np.clip(target, self._arm_range[:, 0], self._arm_range[:, 1])
        d.ctrl[self._arm_act] = self.arm_target
        self.grip_closed = bool(action[10] >= 0.0)
        d.ctrl[self._finger_act] = 0.0 if self.grip_closed else self._finger_open
        if not self.grip_closed and self.holding:
            self._release()
        for w in _SIM_WARNINGS:
            d.warning[w].number = 0
        if c.substeps > 1:  # the same substeps as mj_step(nstep=substeps), the last one apart
            mujoco.mj_step(m, d, nstep=c.substeps - 1)
        mujoco.mj_getState(m, d, self._lag_state, _STATE_SPEC)
        mujoco.mj_step(m, d)
        error = self._sim_error()
        if error is None:
            self._update_grasp()
        return error

    def _sim_error(self) -> str | None:
        d = self.data
        for w in _SIM_WARNINGS:
            if d.warning[w].number:
                return f"MuJoCo warning {mujoco.mjtWarning(w).name} at t={d.time:.3f}s"
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return f"non-finite state at t={d.time:.3f}s"
        return None

    def _update_grasp(self) -> None:
        if self.config.grasp_assist:
            if self.grip_closed and not self.holding and self.apple_in_grasp_zone():
                self._attach()
        else:
            self.holding = self.grip_closed and self._fingers_touch_apple()

    def apple_in_grasp_zone(self) -> bool:
        d = self.data
        return bool(np.linalg.norm(d.xpos[self.apple_body] - d.site_xpos[self.grip_site])
                    < GRASP_RADIUS)

    def _fingers_touch_apple(self) -> bool:
        d, m = self.data, self.model
        touched = set()
        for i in range(d.ncon):
            g1, g2 = d.contact[i].geom1, d.contact[i].geom2
            if self.apple_geom in (g1, g2):
                other = g2 if g1 == self.apple_geom else g1
                touched.add(m.geom_bodyid[other])
        return len(touched & self._pad_bodies) == 2

    def _attach(self) -> None:
        """Welds the apple to the end-effector body at their current relative pose."""
        m, d = self.model, self.data
        p1, p2 = d.xpos[self.eef_body], d.xpos[self.apple_body]
        q1, q2 = d.xquat[self.eef_body], d.xquat[self.apple_body]
        rel_pos = d.xmat[self.eef_body].reshape(3, 3).T @ (p2 - p1)
        q1_inv = np.empty(4)
        mujoco.mju_negQuat(q1_inv, q1)
        rel_quat = np.empty(4)
        mujoco.mju_mulQuat(rel_quat, q1_inv, q2)
        # weld data: anchor (3), relpose position (3), relpose quaternion (4), torque scale
        m.eq_data[self._weld, 0:3] = 0.0
        m.eq_data[self._weld, 3:6] = rel_pos
        m.eq_data[self._weld, 6:10] = rel_quat
        m.eq_data[self._weld, 10] = 1.0
        d.eq_active[self._weld] = 1
        self.holding = True

    def put_apple_in_gripper(self) -> None:
        """Moves the apple between the fingers and attaches it (for start distributions)."""
        d = self.data
        d.qpos[self._apple_qadr:self._apple_qadr + 3] = d.site_xpos[self.grip_site]
        d.qvel[self._apple_dadr:self._apple_dadr + 6] = 0.0
        self.forward()
        self.grip_closed = True
        d.ctrl[self._finger_act] = 0.0
        self._attach()

    def _release(self) -> None:
        self.data.eq_active[self._weld] = 0
        self.holding = False

    # ------------------------------------------------------------------------------------ reading
    def base_pose(self) -> np.ndarray:
        """(x, y, yaw) of the base's pivot in the world."""
        q = self.data.qpos[self._base_qadr]
        return np.array([q[0] + self._yaw_pivot[0], q[1] + self._yaw_pivot[1], _wrap(q[2])])

    def to_base_frame(self, world: np.ndarray) -> np.ndarray:
        """A world point (3,) in the base frame: pivot on the floor, x forward, z up."""
        x, y, yaw = self.base_pose()
        c, s = np.cos(yaw), np.sin(yaw)
        dx, dy = world[0] - x, world[1] - y
        return np.array([c * dx + s * dy, -s * dx + c * dy, world[2]])

    def from_base_frame(self, local: np.ndarray) -> np.ndarray:
        x, y, yaw = self.base_pose()
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([x + c * local[0] - s * local[1], y + s * local[0] + c * local[1],
                         local[2]])

    def arm_qpos(self) -> np.ndarray:
        return self.data.qpos[self._arm_qadr].copy()

    def ee_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.grip_site].copy()

    def ee_rest_pos(self) -> np.ndarray:
        """World position the end-effector has with the arm at rest, for the current base pose."""
        return self.from_base_frame(self._rest_ee_base)

    def apple_pos(self) -> np.ndarray:
        return self.data.xpos[self.apple_body].copy()

    def apple_vel(self) -> np.ndarray:
        return self.data.qvel[self._apple_dadr:self._apple_dadr + 3].copy()

    def sink_center(self) -> np.ndarray:
        return self.data.site_xpos[self.sink_site].copy()

    def in_sink(self, point: np.ndarray) -> bool:
        """Whether a world point lies inside the sink basin's interior box."""
        local = self.data.site_xmat[self.sink_site].reshape(3, 3).T @ (
            point - self.data.site_xpos[self.sink_site])
        return bool(np.all(np.abs(local) <= self.model.site_size[self.sink_site]))

    def _rest_ee_in_base(self) -> np.ndarray:
        scratch = mujoco.MjData(self.model)
        scratch.qpos[self._torso_qadr] = scene.TORSO_HEIGHT
        scratch.qpos[self._arm_qadr] = scene.ARM_REST_QPOS
        self.data, saved = scratch, self.data
        mujoco.mj_kinematics(self.model, scratch)
        local = self.to_base_frame(scratch.site_xpos[self.grip_site])
        self.data = saved
        return local
