"""The asking policy's masked actor-critic: forced decisions carry no policy gradient."""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3.common.policies import MultiInputActorCriticPolicy

from when2ask_manip.mediator.policy import POLICY_KWARGS, DecisionMaskedPolicy
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, observation_space


def _policies():
    space = observation_space(MediatorConfig(depth_size=32, mark_forced=True))
    from gymnasium.spaces import Discrete

    kwargs = dict(lr_schedule=lambda _: 3e-4, **POLICY_KWARGS)
    masked = DecisionMaskedPolicy(space, Discrete(2), **kwargs)
    plain = MultiInputActorCriticPolicy(space, Discrete(2), **kwargs)
    plain.load_state_dict(masked.state_dict())  # the same weights, the same keys
    rng = np.random.default_rng(0)
    obs = {k: torch.as_tensor(rng.uniform(s.low, s.high, (4, *s.shape)).astype(np.float32))
           for k, s in space.spaces.items()}
    obs["forced"] = torch.tensor([[1.0], [0.0], [1.0], [0.0]])
    return masked, plain, obs


def test_forced_rows_are_pinned_and_free_rows_are_the_plain_policys():
    masked, plain, obs = _policies()
    actions = torch.tensor([1, 1, 0, 0])
    values, log_prob, entropy = masked.evaluate_actions(obs, actions)
    p_values, p_log_prob, _ = plain.evaluate_actions(obs, actions)
    free = torch.tensor([False, True, False, True])
    assert torch.allclose(log_prob[free], p_log_prob[free])  # free: the network decides
    assert torch.allclose(log_prob[~free], torch.full((2,), float(np.log(0.5))))
    assert torch.allclose(entropy[~free], torch.full((2,), float(np.log(2.0))))
    assert torch.allclose(values, p_values)  # the critic reads every step
    # PPO's policy terms get no gradient from the forced rows: the gradient of every row's
    # log-probability and entropy is that of the free rows' alone
    def grads(loss):
        masked.zero_grad()
        loss.backward(retain_graph=True)
        return [p.grad.clone() for p in masked.action_net.parameters()]

    every = grads(log_prob.sum() + entropy.sum())
    free_only = grads(log_prob[free].sum() + entropy[free].sum())
    assert all(torch.allclose(a, b) for a, b in zip(every, free_only, strict=True))
    assert any(torch.count_nonzero(g) > 0 for g in free_only)


def test_rollout_forward_and_predict_agree_with_evaluate():
    masked, _, obs = _policies()
    torch.manual_seed(0)
    actions, values, log_prob = masked(obs)
    v2, lp2, _ = masked.evaluate_actions(obs, actions)
    assert torch.allclose(values, v2) and torch.allclose(log_prob, lp2)
    dist = masked.get_distribution(obs)
    assert torch.allclose(dist.distribution.probs[[0, 2]], torch.full((2, 2), 0.5))


def test_ask_bias_starts_a_fresh_policy_asking(tmp_path):
    """PPOConfig.ask_bias: the fresh policy's ask probability at its free decisions follows
    the bias (3: ~0.95, so its argmax asks at every free decision); Never's option choice
    refuses it by name."""
    import pytest
    from stable_baselines3.common.vec_env import DummyVecEnv

    from when2ask_manip.mediator.ppo import PPOConfig, make_ppo
    from when2ask_manip.mediator.protocol import ASK, TaskMediatorConfig
    from when2ask_manip.mediator.task_env import TaskMediatorEnv
    from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask

    def ask_probability(bias: float) -> float:
        venv = DummyVecEnv([lambda: TaskMediatorEnv(MiniGridTask("key-in-box"), None,
                                                    TaskMediatorConfig(mark_forced=True))])
        model = make_ppo(venv, PPOConfig(n_steps=64, batch_size=64, ask_bias=bias), 0, {},
                         tmp_path)
        obs = venv.reset()
        obs["forced"][:] = 0.0  # a free decision
        tensor, _ = model.policy.obs_to_tensor(obs)
        with torch.no_grad():
            probs = model.policy.get_distribution(tensor).distribution.probs
        return float(probs[0, ASK])

    assert abs(ask_probability(0.0) - 0.5) < 0.05
    assert ask_probability(3.0) > 0.9 and ask_probability(-3.0) < 0.1

    from gymnasium.spaces import Discrete

    venv = DummyVecEnv([lambda: TaskMediatorEnv(MiniGridTask("key-in-box"), None)])
    venv.action_space = Discrete(4)  # as Never's option choice
    with pytest.raises(ValueError, match="ask_bias=3.0 needs the ask/keep action"):
        make_ppo(venv, PPOConfig(ask_bias=3.0), 0, {}, tmp_path)
