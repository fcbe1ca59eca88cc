"""The asymmetric critic: its features on hand-made states, the envs' critic state, its PPO
updates (the critic alone learns the value; warm-up leaves the policy as it was), and training
with it end to end, resumed."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from when2ask_manip.config_args import config_from_dict
from when2ask_manip.skills.checkpoint import build_policy
from when2ask_manip.skills.ppo import PPOConfig, explained_variance, ppo_update
from when2ask_manip.skills.privileged_critic import (
    CRITIC_STATE_DIM,
    PrivilegedCritic,
    critic_features,
)
from when2ask_manip.skills.rollout import Collector, make_vec_env
from when2ask_manip.skills.skill_env import SkillEnv, SkillEnvConfig
from when2ask_manip.skills.train import TrainSkillConfig, train_skill
from when2ask_manip.task import PrivilegedState


def _state(**kw) -> PrivilegedState:
    base = dict(spec=None, step=0, base_pose=np.array([1.0, 2.0, np.pi / 2]),
                arm_qpos=np.arange(7) * 0.1, arm_target=np.arange(7) * 0.1 + 0.01,
                ee_pos=np.array([1.0, 2.5, 1.0]), ee_rest_pos=np.array([1.0, 2.4, 1.2]),
                ee_xmat=np.eye(3), grip_closed=False, holding=False,
                apple_pos=np.array([1.2, 2.5, 0.9]), apple_vel=np.zeros(3),
                apple_in_grasp_zone=False, apple_visible=True,
                sink_center=np.array([3.0, 2.0, 0.8]), in_sink=False, placed=False,
                on_floor=False, stage=0)
    return PrivilegedState(**{**base, **kw})


def test_features_are_in_the_base_frame_index_by_index():
    # Base at (1, 2) facing +y: world +x is the base's right (-y), world +y its forward (+x).
    f = critic_features(_state(), goal_pose=np.array([1.0, 3.0, np.pi / 2]), time_frac=0.25,
                        event=True)
    assert f.shape == (CRITIC_STATE_DIM,) and f.dtype == np.float32
    np.testing.assert_allclose(f[0:3], [0.0, -0.2, -0.1], atol=1e-6)  # apple 0.2 m to the right
    np.testing.assert_allclose(f[3:6], [0.1, 0.0, -0.2], atol=1e-6)  # ee ahead of, below rest
    np.testing.assert_allclose(f[12:14], [1.0, 0.0], atol=1e-6)  # goal 1 m straight ahead
    np.testing.assert_allclose(f[14:16], [0.0, 1.0], atol=1e-6)  # already facing its heading
    np.testing.assert_allclose(f[23:30], 0.01, atol=1e-6)  # servo lag
    assert list(f[33:39]) == [0, 0, 0, 0, 0, 1] and f[39] == 0.25
    held = critic_features(_state(holding=True, grip_closed=True), np.zeros(3), 0.0, False)
    assert list(held[33:35]) == [1, 1]


def test_env_critic_state_tracks_the_episode():
    env = SkillEnv(SkillEnvConfig(skill="pick", depth_size=32))
    env.reset(seed=3)
    first = env.critic_state()
    for _ in range(5):
        env.step(env.expert_action())
    later = env.critic_state()
    env.close()
    assert first.shape == later.shape == (CRITIC_STATE_DIM,)
    assert np.isfinite(first).all() and first[39] == 0.0 and later[39] > 0.0
    assert not np.allclose(first[16:23], later[16:23])  # the expert moved the arm


@pytest.fixture(scope="module")
def rollout():
    cfg = SkillEnvConfig(skill="place", depth_size=32)
    vec = make_vec_env(cfg, 2, seed=0, subprocess=False)
    torch.manual_seed(0)
    policy = build_policy("place", base_planes=8, hidden_size=32)
    critic = PrivilegedCritic()
    collector = Collector(vec, policy, critic)
    out = collector.collect(32, rng=np.random.default_rng(0))
    last = collector.bootstrap_value()
    vec.close()
    return policy, critic, out, last


def test_collector_takes_values_from_the_critic(rollout):
    policy, critic, out, last = rollout
    assert out.critic_obs.shape == (32, 2, CRITIC_STATE_DIM)
    with torch.no_grad():
        expected = critic(torch.as_tensor(out.critic_obs)).numpy()
    np.testing.assert_allclose(out.values, expected, atol=1e-6)
    assert last.shape == (2,)


def test_warmup_trains_the_critic_and_leaves_the_policy(rollout):
    policy, critic, out, last = rollout
    policy, critic = _copy(policy), _copy(critic)
    p0, c0 = _params(policy), _params(critic)
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    copt = torch.optim.Adam(critic.parameters(), lr=1e-3)
    stats = ppo_update(policy, opt, out, last, PPOConfig(), np.random.default_rng(0), critic,
                       copt, update_actor=False)
    assert all(torch.equal(p0[k], v) for k, v in _params(policy).items())
    assert any(not torch.equal(c0[k], v) for k, v in _params(critic).items())
    assert "policy_loss" not in stats and stats["value_loss"] > 0
    # With the actor on: the policy moves, but its own value head gets no gradient.
    ppo_update(policy, opt, out, last, PPOConfig(), np.random.default_rng(0), critic, copt)
    p1 = _params(policy)
    assert not torch.equal(p0["actor.weight"], p1["actor.weight"])
    assert torch.equal(p0["critic.weight"], p1["critic.weight"])


def test_a_critic_needs_its_optimizer(rollout):
    policy, critic, out, last = rollout
    opt = torch.optim.Adam(policy.parameters())
    with pytest.raises(ValueError, match="critic_optimizer"):
        ppo_update(policy, opt, out, last, PPOConfig(), np.random.default_rng(0), critic)
    with pytest.raises(ValueError, match="update_actor=False"):
        ppo_update(policy, opt, out, last, PPOConfig(), np.random.default_rng(0),
                   update_actor=False)


def test_explained_variance():
    r = np.array([1.0, 2.0, 3.0])
    assert explained_variance(r, r) == 1.0
    assert explained_variance(np.full(3, 2.0), r) == pytest.approx(0.0)
    assert np.isnan(explained_variance(r, np.ones(3)))


def test_training_with_the_critic_resumes_it(tmp_path):
    kw = dict(skill="place", out_dir=str(tmp_path / "run"), num_envs=2, workers=0,
              depth_size=64, base_planes=8, hidden_size=32, warm_start_steps=0,
              rollout_steps=32, ppo_steps=256, torch_threads=2, privileged_critic=True,
              critic_warmup_steps=128)  # a rollout: 32 steps x 2 envs
    train_skill(config_from_dict(TrainSkillConfig, kw))  # flat: the env's fields move in
    run = tmp_path / "run"
    saved = torch.load(run / "last.pt", weights_only=True)
    history = json.loads((run / "metrics.json").read_text())["history"]
    assert [h["critic_warmup"] for h in history] == [True, True, False, False]
    assert "policy_loss" not in history[0] and "policy_loss" in history[2]
    critic = PrivilegedCritic(**saved["critic"]["kwargs"])
    critic.load_state_dict(saved["critic"]["state_dict"])
    train_skill(config_from_dict(TrainSkillConfig, {**kw, "ppo_steps": 320, "resume": True}))
    resumed = torch.load(run / "last.pt", weights_only=True)["critic"]
    moved = [k for k, v in critic.state_dict().items()
             if not torch.equal(v, resumed["state_dict"][k])]
    assert moved  # one more rollout's updates, from the saved critic
    assert resumed["optimizer"]["state"][0]["step"] == saved["critic"]["optimizer"]["state"][
        0]["step"] + 8  # 4 epochs x 2 minibatches more: the Adam state went on too


def test_warmup_without_the_critic_is_named(tmp_path):
    with pytest.raises(ValueError, match="privileged_critic"):
        TrainSkillConfig(out_dir=str(tmp_path), critic_warmup_steps=10)


def _copy(module: torch.nn.Module) -> torch.nn.Module:
    import copy

    return copy.deepcopy(module)


def _params(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}
