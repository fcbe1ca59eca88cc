"""The engine-backed skill vector env gives the Collector exactly the episodes of gymnasium's."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from when2ask_manip.skills.checkpoint import build_policy
from when2ask_manip.skills.pool_vec_env import PoolSkillVecEnv
from when2ask_manip.skills.rollout import Collector, make_vec_env
from when2ask_manip.skills.skill_env import SkillEnvConfig


def _collect(vec, steps: int = 24):
    torch.manual_seed(0)
    policy = build_policy("navigate", base_planes=8, hidden_size=32)
    collector = Collector(vec, policy)
    collector.restart(3)
    # Sampled actions: Navigate's stop fires early and ends episodes (a wrong stop), so the
    # autoreset inside the workers is exercised.
    out = [collector.collect(steps, rng=np.random.default_rng(k)) for k in range(2)]
    vec.close()
    return out


@pytest.mark.parametrize("workers", [0, 2])
def test_pool_matches_gymnasium_vector_env(workers):
    cfg = SkillEnvConfig(skill="navigate", depth_size=64)
    ref = _collect(make_vec_env(cfg, 3, seed=5, subprocess=False))
    got = _collect(PoolSkillVecEnv(cfg, 3, input_size=32, workers=workers, seed=5))
    assert any(r.dones.any() for r in ref), "no episode ended: the autoreset was not tested"
    for a, b in zip(ref, got, strict=True):
        for k in ("depth", "sensors", "option"):
            np.testing.assert_array_equal(a.obs[k], b.obs[k])
        for k in ("actions", "rewards", "dones", "terminal", "starts"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
        assert a.episode_success == b.episode_success


def test_pool_names_bad_sizes():
    with pytest.raises(ValueError, match="depth_size=64 must be a multiple of input_size=48"):
        PoolSkillVecEnv(SkillEnvConfig(skill="pick", depth_size=64), 2, input_size=48,
                        workers=0)
    vec = PoolSkillVecEnv(SkillEnvConfig(skill="pick", depth_size=64), 2, 32, workers=0)
    with pytest.raises(ValueError, match="1 seeds given for 2 envs"):
        vec.reset(seed=[0])
    with pytest.raises(ValueError, match="actions for 3 envs"):
        vec.step(np.zeros((3, 8), np.float32))
    vec.close()
