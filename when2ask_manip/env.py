"""PickPlaceEnv: the Gymnasium interface to the kitchen Pick&Place task."""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from when2ask_manip.camera import DepthCamera, RGBCamera
from when2ask_manip.config import PickPlaceConfig
from when2ask_manip.scene import HEAD_CAMERA
from when2ask_manip.sim import ACTION_DIM, KitchenSim
from when2ask_manip.specs import EpisodeSpec, load_specs
from when2ask_manip.task import (
    SENSOR_DIM,
    PrivilegedState,
    StageTracker,
    apple_on_floor,
    apple_placed,
    apple_visible,
    sensor_vector,
)

SENSOR_BOUND = 10.0  # |sensor| bound: positions in a 6 m room, angles within pi
START_CLEARANCE = 0.1  # m of free space around the robot's footprint disc at its start pose


class PickPlaceEnv(gym.Env):
    """Mobile Pick&Place in a kitchen: pick the apple off the table and place it in the sink.

    Observation (dict):
      depth: (S, S, 1) float32 in [0, 1], head camera depth (m) clipped to [0, depth_max] and
        divided by it; rendered from collision geometry; S = depth_size (absent if use_depth
        is False); with depth_dtype="uint8", uint8 in [0, 255] (the same times 255, rounded).
      sensors: (24,) float32, base frame = base pivot on the floor, x forward, z up:
        [0:7] arm joint positions (rad); [7:10] end-effector position in the base frame (m);
        [10] is-holding (0/1); [11:14] apple minus end-effector, base frame (m);
        [14:17] sink goal (basin centre) minus end-effector, base frame (m);
        [17] apple xy distance from the base (m), [18] its bearing (rad, + = left);
        [19] sink goal xy distance from the base (m), [20] its bearing (rad);
        [21:24] end-effector minus its rest position, base frame (m).
    Action: (12,) in [-1, 1], clipped: [0] forward, [1] lateral velocity (x max_base_speed),
      [2] yaw rate (x max_yaw_rate), [3:10] arm joint-position deltas (x max_joint_delta),
      [10] grip (>= 0 close, < 0 open), [11] stop (> 0: the running skill says it is done;
      reported as info["stop"], it does not end the episode).
    Reward: +1 Stage1 (apple picked up), +1 Stage2 (base at the sink holding it), +5 Stage3
      (apple at rest in the basin, released); each once, in order.
    Episode end: terminated on Stage3 or when the apple falls to the floor; truncated at
      max_episode_steps or on a physics error (info["sim_error"] says which).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, config: PickPlaceConfig | None = None, **kwargs: Any) -> None:
        if config is not None and kwargs:
            raise ValueError("pass either a PickPlaceConfig or keyword options, not both")
        self.config = config if config is not None else PickPlaceConfig.from_kwargs(**kwargs)
        c = self.config
        self.render_mode = c.render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(c.control_hz))}
        self.specs = load_specs(c.split)
        self.sim = KitchenSim(c)
        obs_spaces: dict[str, spaces.Space] = {
            "sensors": spaces.Box(-SENSOR_BOUND, SENSOR_BOUND, (SENSOR_DIM,), np.float32)}
        if c.use_depth:
            shape = (c.depth_size, c.depth_size, 1)
            depth_space = (spaces.Box(0, 255, shape, np.uint8) if c.depth_dtype == "uint8"
                           else spaces.Box(0.0, 1.0, shape, np.float32))
            obs_spaces = {"depth": depth_space, **obs_spaces}
        self.observation_space = spaces.Dict(obs_spaces)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        # Seconds spent rendering head depth since construction (the engine's stage shares,
        # scripts/bench_rollout.py: render against the rest of a worker's step).
        self.render_s = 0.0
        self._depth = (DepthCamera(self.sim.model, HEAD_CAMERA, c.depth_size, c.depth_max)
                       if c.use_depth else None)
        self._rgb: RGBCamera | None = None
        self.episode_spec: EpisodeSpec = self.specs[c.spec_index or 0]
        self._stages = StageTracker()
        self._steps = 0
        self._last_obs: dict[str, np.ndarray] | None = None

    # --------------------------------------------------------------------------- gymnasium API
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        """Starts an episode; options: {"spec_index": i} overrides the config's spec choice."""
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - {"spec_index"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; allowed: ['spec_index']")
        index = options.get("spec_index", self.config.spec_index)
        if index is None:
            index = int(self.np_random.integers(self.config.spec_pool or len(self.specs)))
        elif isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not (
                0 <= index < len(self.specs)):
            raise ValueError(f"spec_index={index!r} is not allowed for split "
                             f"{self.config.split!r}; use an int in [0, {len(self.specs) - 1}]")
        self.episode_spec = self.specs[int(index)]
        self.sim.reset(self.episode_spec, self._sample_start_pose())
        self._stages = StageTracker()
        self._steps = 0
        obs = self._observe()
        return obs, self._info(stop=False)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_DIM,):
            raise ValueError(f"action has shape {action.shape}; expected ({ACTION_DIM},)")
        if not np.isfinite(action).all():
            raise ValueError(f"action has non-finite entries {action.tolist()}; all 12 must be "
                             "finite (values outside [-1, 1] are clipped)")
        action = np.clip(action, -1.0, 1.0)
        error = self.sim.step(action)
        self._steps += 1
        stop = bool(action[11] > 0.0)
        if error is not None:
            # The last good observation stands in: the state that produced the error is garbage.
            info = {**self._info(stop), "sim_error": error}
            return self._last_obs, 0.0, False, True, info  # type: ignore[return-value]
        reward = self._stages.update(self.sim)
        info = self._info(stop)
        terminated = self._stages.stage == 3 or apple_on_floor(self.sim)
        truncated = not terminated and self._steps >= self.config.max_episode_steps
        return self._observe(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 from the third-person camera, with visual meshes."""
        if self.render_mode != "rgb_array":
            return None
        return self.render_camera("third_person")

    def render_camera(self, camera: str) -> np.ndarray:
        """An RGB frame from any named camera ("third_person", "overhead", "head_depth", ...)."""
        if self._rgb is None:
            self._rgb = RGBCamera(self.sim.model, self.config.render_width,
                                  self.config.render_height)
        return self._rgb.render(self.sim.data, camera)

    def close(self) -> None:
        for cam in (self._depth, self._rgb):
            if cam is not None:
                cam.close()
        self._depth = self._rgb = None

    # ------------------------------------------------------------------------------ privileged
    def privileged_state(self) -> PrivilegedState:
        """Ground truth for scripted experts, the translator and tests; not for learned policies."""
        sim = self.sim
        return PrivilegedState(
            spec=self.episode_spec, step=self._steps, base_pose=sim.base_pose(),
            arm_qpos=sim.arm_qpos(), arm_target=sim.arm_target.copy(), ee_pos=sim.ee_pos(),
            ee_rest_pos=sim.ee_rest_pos(),
            ee_xmat=sim.data.site_xmat[sim.grip_site].reshape(3, 3).copy(),
            grip_closed=sim.grip_closed, holding=sim.holding, apple_pos=sim.apple_pos(),
            apple_vel=sim.apple_vel(), apple_in_grasp_zone=sim.apple_in_grasp_zone(),
            apple_visible=apple_visible(sim, self.config.head_camera_fovy),
            sink_center=sim.sink_center(), in_sink=sim.in_sink(sim.apple_pos()),
            placed=apple_placed(sim),
            on_floor=apple_on_floor(sim), stage=self._stages.stage,
        )

    def get_state(self) -> dict:
        """The episode's whole state (plain values, picklable): physics, grasp weld, stage
        flags, step count, last observation. set_state on any PickPlaceEnv of the same config
        replays the same steps from here (the oracle's lookahead, tests)."""
        return {"spec_index": self.episode_spec.index, "sim": self.sim.get_state(),
                "stages": list(self._stages.done), "steps": self._steps,
                "last_obs": {k: v.copy() for k, v in (self._last_obs or {}).items()}}

    def set_state(self, state: dict) -> None:
        """Restores get_state's dict."""
        self.episode_spec = self.specs[int(state["spec_index"])]
        self.sim.lay_out(self.episode_spec)
        self.sim.set_state(state["sim"])
        self._stages = StageTracker()
        self._stages.done = list(state["stages"])
        self._steps = int(state["steps"])
        self._last_obs = {k: v.copy() for k, v in state["last_obs"].items()}

    def teleport_base(self, pose: np.ndarray) -> dict[str, np.ndarray]:
        """Moves the base to (x, y, yaw) at once and returns the new observation.

        For tests, demonstrations and skill-specific start distributions; the arm, the
        gripper and a held apple move with the base."""
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (3,) or not np.isfinite(pose).all():
            raise ValueError(f"pose {pose.tolist()} must be three finite numbers (x, y, yaw)")
        self.sim.set_base_pose(pose)
        self.sim.forward()
        return self._observe()

    def start_holding(self) -> dict[str, np.ndarray]:
        """Puts the apple in the closed gripper at once and returns the new observation.

        For skill start distributions (Navigate(sink) and Place begin holding the apple)."""
        self.sim.put_apple_in_gripper()
        return self._observe()

    def arm_jacobian(self) -> np.ndarray:
        """(6, 7) world-frame [linear; angular] Jacobian of the grip site w.r.t. the arm joints."""
        import mujoco

        sim = self.sim
        jacp = np.zeros((3, sim.model.nv))
        jacr = np.zeros((3, sim.model.nv))
        mujoco.mj_jacSite(sim.model, sim.data, jacp, jacr, sim.grip_site)
        return np.vstack([jacp, jacr])[:, sim._arm_dadr]

    # --------------------------------------------------------------------------------- helpers
    def _observe(self) -> dict[str, np.ndarray]:
        obs = {"sensors": sensor_vector(self.sim)}
        if self._depth is not None:
            t0 = time.perf_counter()
            depth = self._depth.render(self.sim.data)  # (S, S, 1) float32 in [0, 1]
            self.render_s += time.perf_counter() - t0
            if self.config.depth_dtype == "uint8":
                depth = np.rint(depth * 255.0).astype(np.uint8)
            obs = {"depth": depth, **obs}
        self._last_obs = obs
        return obs

    def _stage_info(self) -> dict[str, Any]:
        done = self._stages.done
        return {"stage1": done[0], "stage2": done[1], "stage3": done[2],
                "stage": self._stages.stage, "is_success": done[2]}

    def _info(self, stop: bool) -> dict[str, Any]:
        return {"stop": stop, "holding": self.sim.holding, "spec_index": self.episode_spec.index,
                **self._stage_info()}

    def _sample_start_pose(self) -> np.ndarray:
        plan = self.episode_spec.floor_plan()
        for _ in range(10_000):
            xy = self.np_random.uniform(-2.6, 2.6, size=2)
            if plan.is_free(xy, START_CLEARANCE):
                return np.array([xy[0], xy[1], self.np_random.uniform(-np.pi, np.pi)])
        spec = self.episode_spec
        raise RuntimeError(f"no free start pose found in spec {spec.split}/{spec.index}")
