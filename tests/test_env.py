"""PickPlaceEnv: Gymnasium conformance, determinism, observations, depth, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from when2ask_manip import ENV_ID
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.floorplan import ROOM_HALF
from when2ask_manip.task import SENSOR_DIM, SENSOR_NAMES


def test_check_env_on_registered_id():
    env = gym.make(ENV_ID, depth_size=64, render_mode="rgb_array", render_width=160,
                   render_height=120)
    check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_make_accepts_config_fields():
    env = gym.make(ENV_ID, depth_size=32, split="test", spec_index=7, grasp_assist=False)
    obs, info = env.reset(seed=3)
    assert obs["depth"].shape == (32, 32, 1) and obs["depth"].dtype == np.float32
    assert obs["sensors"].shape == (SENSOR_DIM,) and len(SENSOR_NAMES) == SENSOR_DIM
    assert info["spec_index"] == 7 and env.unwrapped.config.grasp_assist is False
    env.close()


def test_same_seed_same_actions_identical_observations():
    envs = [PickPlaceEnv(split="train", depth_size=64) for _ in range(2)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(50, 12))
    traces = []
    for env in envs:
        obs, _ = env.reset(seed=123)
        trace = [obs]
        for a in actions:
            obs, *_ = env.step(a)
            trace.append(obs)
        traces.append(trace)
        env.close()
    for a, b in zip(*traces, strict=True):
        np.testing.assert_array_equal(a["depth"], b["depth"])
        np.testing.assert_array_equal(a["sensors"], b["sensors"])


def test_reset_seed_controls_spec_and_start_pose(physics_env):
    poses = []
    for seed in (1, 1, 2):
        physics_env.reset(seed=seed)
        poses.append((physics_env.episode_spec.index, physics_env.privileged_state().base_pose))
    assert poses[0][0] == poses[1][0]
    np.testing.assert_array_equal(poses[0][1], poses[1][1])
    assert not np.allclose(poses[0][1], poses[2][1])


def test_spec_pool_keeps_drawn_specs_to_the_first_n_and_names_no_other():
    env = PickPlaceEnv(split="train", use_depth=False, spec_pool=3)
    try:
        drawn = set()
        for seed in range(30):
            env.reset(seed=seed)
            drawn.add(env.episode_spec.index)
        assert drawn == {0, 1, 2}
        env.reset(seed=0, options={"spec_index": 950})  # a named spec is still allowed
        assert env.episode_spec.index == 950
    finally:
        env.close()


def test_observation_in_space_and_sensor_layout(small_env):
    obs, _ = small_env.reset(seed=0)
    assert small_env.observation_space.contains(obs)
    s, state = obs["sensors"], small_env.privileged_state()
    np.testing.assert_allclose(s[0:7], state.arm_qpos, atol=1e-6)
    assert s[10] == 0.0  # not holding at the start
    np.testing.assert_allclose(s[21:24], 0.0, atol=1e-3)  # arm starts at rest
    d = state.apple_pos[:2] - state.base_pose[:2]
    assert s[17] == pytest.approx(np.linalg.norm(d), abs=1e-5)


def test_out_of_range_actions_are_clipped():
    results = []
    for scale in (1.0, 7.5):
        env = PickPlaceEnv(split="test", use_depth=False)
        env.reset(seed=5)
        a = np.zeros(12)
        a[0], a[4], a[10] = scale, -scale, -scale
        for _ in range(5):
            obs, *_ = env.step(a)
        results.append(obs["sensors"])
        env.close()
    np.testing.assert_array_equal(results[0], results[1])


def _pixel_ray(data, cam: int, row: int, col: int, size: int, fovy_deg: float) -> np.ndarray:
    """World direction of a pixel's ray, scaled so its camera-frame z component is -1."""
    f = (size / 2) / np.tan(np.radians(fovy_deg) / 2)
    local = np.array([(col + 0.5 - size / 2) / f, -(row + 0.5 - size / 2) / f, -1.0])
    return data.cam_xmat[cam].reshape(3, 3) @ local


def test_depth_matches_distance_to_a_wall(small_env):
    small_env.reset(seed=0)
    obstacles = small_env.episode_spec.obstacles()
    m, d = small_env.sim.model, small_env.sim.data
    cam, size, row, col = m.camera("head_depth").id, 64, 32, 4  # left of the arm, mid-height

    def clear(x0: float, y: float) -> bool:  # nothing but the wall along this pixel's ray
        small_env.teleport_base(np.array([x0, y, 0.0]))
        ray = _pixel_ray(d, cam, row, col, size, small_env.config.head_camera_fovy)
        t = (ROOM_HALF - d.cam_xpos[cam][0]) / ray[0]
        pts = [d.cam_xpos[cam][:2] + s * t * ray[:2] for s in np.linspace(0.05, 1.0, 30)]
        return all(o.distance(p) > 0.1 for o in obstacles for p in pts)

    y = next(y for y in np.linspace(-2.4, 1.2, 37) if clear(1.2, y) and clear(1.7, y))
    depths = []
    for x in (1.2, 1.7):
        obs = small_env.teleport_base(np.array([x, y, 0.0]))
        ray = _pixel_ray(d, cam, row, col, size, small_env.config.head_camera_fovy)
        expected = (ROOM_HALF - d.cam_xpos[cam][0]) / ray[0]  # planar depth of the wall point
        measured = float(obs["depth"][row, col, 0]) * small_env.config.depth_max
        assert measured == pytest.approx(expected, rel=0.02)
        depths.append(measured)
    # Half a metre closer to the wall: this pixel's planar depth shrinks by 0.5 / ray_x.
    assert depths[0] - depths[1] == pytest.approx(0.5 / ray[0], rel=0.05)


@pytest.mark.parametrize("kwargs, fragment", [
    ({"depth_size": 0}, "depth_size=0"),
    ({"depth_size": 64.0}, "depth_size=64.0"),
    ({"split": "val"}, "split='val'"),
    ({"split": "train", "spec_index": 1000}, "spec_index=1000"),
    ({"split": "test", "spec_pool": 101}, "spec_pool=101"),
    ({"spec_pool": -1}, "spec_pool=-1"),
    ({"render_mode": "human"}, "render_mode='human'"),
    ({"physics_timestep": 0.003}, "physics_timestep=0.003"),
    ({"colour": "red"}, "colour"),
    ({"physics_timestep": float("inf")}, "physics_timestep=inf"),
    ({"depth_max": float("inf")}, "depth_max=inf"),
    ({"depth_max": 1e-9}, "depth_max=1e-09"),
    ({"head_camera_pitch": float("nan")}, "head_camera_pitch=nan"),
    ({"control_hz": float("inf")}, "control_hz=inf"),
    ({"grasp_assist": "no"}, "grasp_assist='no'"),
    ({"use_depth": 1}, "use_depth=1"),
    ({"depth_dtype": "int16"}, "depth_dtype='int16'"),
])
def test_bad_config_raises_naming_the_value(kwargs, fragment):
    with pytest.raises(ValueError, match="allowed|must|divide") as err:
        PickPlaceEnv(**kwargs)
    assert fragment in str(err.value)


def test_bad_actions_raise(physics_env):
    physics_env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(11,\)"):
        physics_env.step(np.zeros(11))
    bad = np.zeros(12)
    bad[3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        physics_env.step(bad)
    with pytest.raises(ValueError, match="spec_index=100"):
        physics_env.reset(seed=0, options={"spec_index": 100})


def test_physics_blow_up_truncates_with_sim_error(physics_env):
    obs0, _ = physics_env.reset(seed=0)
    physics_env.sim.data.qvel[:] = 1e30  # unit test of the error path: corrupt the state
    obs, reward, terminated, truncated, info = physics_env.step(np.zeros(12))
    assert truncated and not terminated and reward == 0.0
    assert "sim_error" in info and "t=" in info["sim_error"]
    assert np.isfinite(obs["sensors"]).all()


def test_horizon_truncates():
    env = PickPlaceEnv(split="test", use_depth=False, max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.zeros(12))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    env.close()


def test_depth_frames_do_not_depend_on_the_offscreen_buffer(small_env):
    """The depth camera renders into a buffer of its own size without anti-aliasing (faster
    on the software rasteriser); its frames equal a renderer on the scene's 1280² 4x buffer."""
    import mujoco

    from when2ask_manip.camera import DEPTH_GROUPS, _scene_option
    from when2ask_manip.scene import HEAD_CAMERA

    small_env.reset(seed=3)
    ours = small_env._depth.render(small_env.sim.data)[..., 0].copy()
    model = small_env.sim.model
    assert model.vis.global_.offwidth == 1280 and model.vis.quality.offsamples == 4
    ref = mujoco.Renderer(model, 64, 64)
    ref.enable_depth_rendering()
    ref.update_scene(small_env.sim.data, camera=model.camera(HEAD_CAMERA).id,
                     scene_option=_scene_option(DEPTH_GROUPS))
    depth = np.clip(ref.render(), 0.0, small_env.config.depth_max) / small_env.config.depth_max
    ref.close()
    assert np.allclose(ours, depth, atol=1e-6) and ours.std() > 0.01


def test_a_failing_script_prints_its_error_and_no_robosuite_or_egl_noise():
    import subprocess
    import sys

    code = ("from when2ask_manip.env import PickPlaceEnv\n"
            "env = PickPlaceEnv(render_mode='rgb_array')\n"
            "env.reset(seed=0)\nenv.render()\n"
            "raise SystemExit('failed on purpose')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 1
    assert proc.stderr.strip() == "failed on purpose", proc.stderr


def test_make_max_episode_steps_is_gymnasiums_time_limit_within_the_env_horizon():
    """gymnasium.make consumes max_episode_steps for its TimeLimit (the env never sees it), as
    the README says; the env's own horizon is PickPlaceConfig.max_episode_steps."""
    env = gym.make(ENV_ID, use_depth=False, max_episode_steps=5)
    env.reset(seed=0)
    truncated = [env.step(np.zeros(12))[3] for _ in range(5)]
    assert truncated == [False] * 4 + [True]
    assert env.unwrapped.config.max_episode_steps == 1500
    env.close()
    own = PickPlaceEnv(use_depth=False, max_episode_steps=3)
    own.reset(seed=0)
    assert [own.step(np.zeros(12))[3] for _ in range(3)] == [False, False, True]
    own.close()


def test_uint8_depth_is_an_image_to_stock_sb3_policies():
    """depth_dtype="uint8": the float depth times 255, rounded; SB3's check_env sees an image
    (no warning) and a stock MultiInputPolicy puts a CNN on it instead of flattening it."""
    import warnings

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_checker import check_env as sb3_check_env
    from stable_baselines3.common.torch_layers import NatureCNN

    floats = PickPlaceEnv(split="test", depth_size=64)
    ints = PickPlaceEnv(split="test", depth_size=64, depth_dtype="uint8")
    a, _ = floats.reset(seed=3)
    b, _ = ints.reset(seed=3)
    assert b["depth"].dtype == np.uint8 and ints.observation_space["depth"].contains(b["depth"])
    np.testing.assert_array_equal(b["depth"], np.rint(a["depth"] * 255).astype(np.uint8))
    assert b["depth"].max() > b["depth"].min()  # a real picture, not a constant
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(ints, warn=True)
    assert not [w for w in caught if "image" in str(w.message).lower()], \
        [str(w.message) for w in caught]
    model = PPO("MultiInputPolicy", ints, n_steps=8, batch_size=8, device="cpu")
    assert isinstance(model.policy.features_extractor.extractors["depth"], NatureCNN)
    with pytest.raises(ValueError, match="depth_dtype='int16' is not allowed"):
        PickPlaceEnv(depth_dtype="int16")
    floats.close()
    ints.close()
