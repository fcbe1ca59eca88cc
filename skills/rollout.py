"""Vectorised skill environments and the recurrent rollout collector shared by DAgger and PPO."""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch

from when2ask_manip.skills.policy import SkillPolicy
from when2ask_manip.skills.privileged_critic import PrivilegedCritic
from when2ask_manip.skills.skill_env import SkillEnv, SkillEnvConfig


def env_seeds(seed: int, num_envs: int) -> list[int]:
    """Reset seeds of a vector env's envs: env k gets seed + 1000 k."""
    return [seed + 1000 * k for k in range(num_envs)]


def make_vec_env(config: SkillEnvConfig, num_envs: int, seed: int,
                 subprocess: bool = True) -> gym.vector.VectorEnv:
    """gymnasium's vector env of num_envs SkillEnvs (subprocesses by default; episodes reset in the
    step that ends them): the reference the engine's pool (pool_vec_env.py, what training runs
    on) is tested and benchmarked against."""
    fns = [lambda: SkillEnv(config) for _ in range(num_envs)]
    mode = gym.vector.AutoresetMode.SAME_STEP
    vec = (gym.vector.AsyncVectorEnv(fns, autoreset_mode=mode, context="forkserver")
           if subprocess and num_envs > 1 else
           gym.vector.SyncVectorEnv(fns, autoreset_mode=mode))
    vec.reset(seed=env_seeds(seed, num_envs))
    return vec


def pool_depth(depth: np.ndarray, size: int) -> np.ndarray:
    """(..., S, S, 1) -> (..., size, size, 1) by block averaging (S a multiple of size)."""
    s = depth.shape[-2]
    if s == size:
        return depth
    if s % size:
        raise ValueError(f"depth side {s} is not a multiple of the policy input {size}")
    k = s // size
    lead = depth.shape[:-3]
    return depth.reshape(*lead, size, k, size, k, 1).mean(axis=(-4, -2))


@dataclass
class Rollout:
    """T steps of N envs, time-major, plus the recurrent state at the first step."""

    obs: dict[str, np.ndarray]  # depth (T, N, s, s, 1) float16, sensors (T, N, 24), option
    prev_actions: np.ndarray  # (T, N, A) action taken before each step (zero at a start)
    starts: np.ndarray  # (T, N) first step of an episode
    actions: np.ndarray  # (T, N, A) executed
    expert: np.ndarray  # (T, N, A) the expert's label (DAgger) or zeros
    logp: np.ndarray  # (T, N) log-probability of the executed action under the policy
    values: np.ndarray  # (T, N)
    rewards: np.ndarray  # (T, N)
    dones: np.ndarray  # (T, N) the episode ended after this step (terminated or timed out)
    terminal: np.ndarray  # (T, N) ended by success or failure (no bootstrap)
    state0: tuple[np.ndarray, np.ndarray]  # (layers, N, hidden) each
    episode_success: list[bool] = field(default_factory=list)  # episodes finished in it
    episode_returns: list[float] = field(default_factory=list)
    critic_obs: np.ndarray | None = None  # (T, N, CRITIC_STATE_DIM) with a privileged critic


class Collector:
    """Steps a vector env with the policy (or the expert, DAgger-mixed), keeping LSTM state.
    With a `critic` (an asymmetric one on the envs' `critic_state()`), values come from it
    instead of the policy's own head."""

    def __init__(self, vec: gym.vector.VectorEnv, policy: SkillPolicy,
                 critic: PrivilegedCritic | None = None) -> None:
        self.vec, self.policy, self.critic = vec, policy, critic
        n = vec.num_envs
        self.n = n
        self.size = policy.kwargs["input_size"]
        self.restart()

    def restart(self, seed: int | None = None) -> None:
        """Fresh episodes in every env (env k reset with seed + 1000 k when given), so that
        what follows depends on the seed alone, not on the episodes that were running."""
        n = self.n
        obs, _ = self.vec.reset(seed=None if seed is None else env_seeds(seed, n))
        self.obs = self._prep(obs)
        self.starts = np.ones(n, bool)
        self.prev_action = np.zeros((n, self.policy.action_dim), np.float32)
        self.state = self.policy.initial_state(n)
        self._returns = np.zeros(n)
        self._expert_acts = np.zeros(n, bool)  # who acts in each env's current episode

    def _prep(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"depth": pool_depth(obs["depth"], self.size).astype(np.float16),
                "sensors": obs["sensors"].astype(np.float32),
                "option": obs["option"].astype(np.float32)}

    @torch.no_grad()
    def collect(self, steps: int, expert_prob: float = 0.0, want_labels: bool = False,
                deterministic: bool = False, rng: np.random.Generator | None = None
                ) -> Rollout:
        """expert_prob: chance that the expert acts for a whole episode instead of the policy
        (DAgger's beta, drawn per episode so that each trajectory is one actor's); want_labels
        records the expert's action at every step."""
        rng = rng or np.random.default_rng()
        n, a_dim = self.n, self.policy.action_dim
        buf = {k: np.zeros((steps, *v.shape), v.dtype) for k, v in self.obs.items()}
        prev = np.zeros((steps, n, a_dim), np.float32)
        starts = np.zeros((steps, n), bool)
        actions = np.zeros((steps, n, a_dim), np.float32)
        expert = np.zeros((steps, n, a_dim), np.float32)
        logp, values, rewards = (np.zeros((steps, n), np.float32) for _ in range(3))
        dones, terminal = np.zeros((steps, n), bool), np.zeros((steps, n), bool)
        critic_obs = None if self.critic is None else \
            np.zeros((steps, n, self.critic.kwargs["in_dim"]), np.float32)
        state0 = tuple(s.numpy().copy() for s in self.state)
        out_success: list[bool] = []
        out_returns: list[float] = []
        for t in range(steps):
            for k in buf:
                buf[k][t] = self.obs[k]
            prev[t] = self.prev_action * (~self.starts)[:, None]
            draw = rng.random(n) < expert_prob
            self._expert_acts = np.where(self.starts, draw, self._expert_acts)
            starts[t] = self.starts
            mean, value, self.state = self.policy(
                {k: torch.as_tensor(v[None], dtype=torch.float32) for k, v in self.obs.items()},
                torch.as_tensor(prev[t][None]), torch.as_tensor(starts[t][None]), self.state)
            mean, value = mean[0], value[0]
            dist = self.policy.distribution(mean)
            act = mean if deterministic else dist.sample()
            act_np = act.numpy()
            if want_labels or expert_prob > 0:
                labels = np.stack(self.vec.call("expert_action")).astype(np.float32)
                expert[t] = labels
                act_np = np.where(self._expert_acts[:, None], labels, act_np)
            actions[t] = act_np
            logp[t] = dist.log_prob(torch.as_tensor(act_np)).sum(-1).numpy()
            if critic_obs is not None:
                critic_obs[t] = self._critic_state()
                value = self.critic(torch.as_tensor(critic_obs[t]))
            values[t] = value.numpy()
            obs, reward, term, trunc, info = self.vec.step(np.clip(act_np, -1.0, 1.0))
            rewards[t] = reward
            done = term | trunc
            dones[t], terminal[t] = done, term
            self._returns += reward
            for i in np.flatnonzero(done):
                out_success.append(bool(info["final_info"]["success"][i]))
                out_returns.append(float(self._returns[i]))
                self._returns[i] = 0.0
            self.obs = self._prep(obs)
            self.prev_action = np.clip(act_np, -1.0, 1.0).astype(np.float32)
            self.starts = done
        return Rollout(buf, prev, starts, actions, expert, logp, values, rewards, dones,
                       terminal, state0, out_success, out_returns, critic_obs)

    def _critic_state(self) -> np.ndarray:
        """(N, CRITIC_STATE_DIM): the envs' current privileged state, as the critic reads it."""
        return np.stack(self.vec.call("critic_state")).astype(np.float32)

    @torch.no_grad()
    def bootstrap_value(self) -> np.ndarray:
        """V of the observation after the last collected step, (N,)."""
        if self.critic is not None:
            return self.critic(torch.as_tensor(self._critic_state())).numpy()
        _, value, _ = self.policy(
            {k: torch.as_tensor(v[None], dtype=torch.float32) for k, v in self.obs.items()},
            torch.as_tensor((self.prev_action * (~self.starts)[:, None])[None]),
            torch.as_tensor(self.starts[None]), self.state)
        return value[0].numpy()
