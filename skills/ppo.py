"""Recurrent PPO (GAE, clipped objective) and the DAgger behaviour-cloning loss on skill policies.

Own implementation rather than sb3-contrib's RecurrentPPO because the skill policy needs three
things it does not offer together: a previous-action input, one 2-layer LSTM shared by actor
and critic with the critic's gradient flowing into it (RecurrentPPO's `shared_lstm` detaches it),
and the same module trained by behaviour cloning first (the DAgger warm start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from when2ask_manip.skills.policy import SkillPolicy
from when2ask_manip.skills.privileged_critic import PrivilegedCritic
from when2ask_manip.skills.rollout import Rollout


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (CleanRL's defaults where they fit a short CPU budget)."""

    gamma: float = 0.99  # discount
    gae_lambda: float = 0.95  # GAE's lambda
    clip: float = 0.2  # ratio clip
    epochs: int = 4  # passes over each rollout
    minibatches: int = 2  # minibatches per pass, split by environment (whole sequences)
    lr: float = 1e-4  # Adam learning rate
    value_coef: float = 0.5  # value loss weight
    entropy_coef: float = 0.0  # entropy bonus weight
    max_grad_norm: float = 0.5  # gradient clip
    bc_coef: float = 0.0  # weight of an expert-imitation term kept during PPO (0 = pure PPO)


def columns(rollouts: list[Rollout]) -> dict[str, np.ndarray]:
    """Stacks every env column of several equal-length rollouts side by side: (T, M, ...)."""
    out: dict[str, np.ndarray] = {}
    for k in ("depth", "sensors", "option"):
        out[k] = np.concatenate([r.obs[k] for r in rollouts], 1)
    for k in ("prev_actions", "starts", "actions", "expert", "logp", "values", "rewards"):
        out[k] = np.concatenate([getattr(r, k) for r in rollouts], 1)
    if all(r.critic_obs is not None for r in rollouts):
        out["critic_obs"] = np.concatenate([r.critic_obs for r in rollouts], 1)
    out["h0"] = np.concatenate([r.state0[0] for r in rollouts], 1)
    out["c0"] = np.concatenate([r.state0[1] for r in rollouts], 1)
    return out


def run_columns(policy: SkillPolicy, data: dict[str, np.ndarray], idx: np.ndarray
                ) -> tuple[torch.Tensor, torch.Tensor]:
    """Re-runs the policy over columns idx from their stored initial state: mean, value."""
    obs = {k: torch.as_tensor(data[k][:, idx], dtype=torch.float32)
           for k in ("depth", "sensors", "option")}
    state = (torch.as_tensor(data["h0"][:, idx]), torch.as_tensor(data["c0"][:, idx]))
    mean, value, _ = policy(obs, torch.as_tensor(data["prev_actions"][:, idx]),
                            torch.as_tensor(data["starts"][:, idx]), state)
    return mean, value


def gae(rollout: Rollout, last_value: np.ndarray, gamma: float, lam: float
        ) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns (T, N). A time-limit end bootstraps from the last value seen."""
    T = rollout.rewards.shape[0]
    adv = np.zeros_like(rollout.rewards)
    last = np.zeros(rollout.rewards.shape[1], np.float32)
    for t in reversed(range(T)):
        next_value = last_value if t == T - 1 else rollout.values[t + 1]
        timeout = rollout.dones[t] & ~rollout.terminal[t]
        # After a reset the next value belongs to another episode: use V(s_t) for time-outs.
        next_value = np.where(rollout.dones[t], np.where(timeout, rollout.values[t], 0.0),
                              next_value)
        delta = rollout.rewards[t] + gamma * next_value - rollout.values[t]
        last = delta + gamma * lam * (~rollout.dones[t]) * last
        adv[t] = last
    return adv, adv + rollout.values


def explained_variance(values: np.ndarray, returns: np.ndarray) -> float:
    """1 - Var(returns - values) / Var(returns): 1 is a perfect critic, <= 0 a useless one."""
    var = float(np.var(returns))
    return float("nan") if var == 0 else 1.0 - float(np.var(returns - values)) / var


def ppo_update(policy: SkillPolicy, optimizer: torch.optim.Optimizer, rollout: Rollout,
               last_value: np.ndarray, cfg: PPOConfig, rng: np.random.Generator,
               critic: PrivilegedCritic | None = None,
               critic_optimizer: torch.optim.Optimizer | None = None,
               update_actor: bool = True) -> dict:
    """Clipped-PPO epochs over one rollout; minibatches are groups of whole env sequences so
    the LSTM state runs forward exactly as it did during collection.

    With a privileged `critic` (its own optimizer) the value loss trains it alone: the policy's
    loss has no value term, so no value gradient reaches the LSTM. update_actor=False trains
    the critic only (its warm-up, while the policy keeps collecting as it is)."""
    if (critic is None) != (critic_optimizer is None):
        raise ValueError("a privileged critic needs its own optimizer (critic_optimizer)")
    if not update_actor and critic is None:
        raise ValueError("update_actor=False trains the privileged critic only; none given")
    adv, returns = gae(rollout, last_value, cfg.gamma, cfg.gae_lambda)
    data = columns([rollout])
    n = rollout.rewards.shape[1]
    adv_t, ret_t = torch.as_tensor(adv), torch.as_tensor(returns)
    stats: dict[str, list[float]] = {"policy_loss": [], "value_loss": [], "approx_kl": [],
                                     "clip_frac": []}
    ev = explained_variance(rollout.values, returns)
    for _ in range(cfg.epochs):
        for idx in np.array_split(rng.permutation(n), cfg.minibatches):
            if critic is not None:
                value = critic(torch.as_tensor(data["critic_obs"][:, idx]))
                v_loss = 0.5 * (value - ret_t[:, idx]).pow(2).mean()
                critic_optimizer.zero_grad()
                (cfg.value_coef * v_loss).backward()
                torch.nn.utils.clip_grad_norm_(critic.parameters(), cfg.max_grad_norm)
                critic_optimizer.step()
                stats["value_loss"].append(v_loss.item())
                if not update_actor:
                    continue
            mean, value = run_columns(policy, data, idx)
            dist = policy.distribution(mean)
            logp = dist.log_prob(torch.as_tensor(data["actions"][:, idx])).sum(-1)
            ratio = (logp - torch.as_tensor(data["logp"][:, idx])).exp()
            a = adv_t[:, idx]
            a = (a - a.mean()) / (a.std() + 1e-8)
            pg = -torch.min(ratio * a, ratio.clamp(1 - cfg.clip, 1 + cfg.clip) * a).mean()
            loss = pg - cfg.entropy_coef * dist.entropy().sum(-1).mean()
            if critic is None:
                v_loss = 0.5 * (value - ret_t[:, idx]).pow(2).mean()
                loss = loss + cfg.value_coef * v_loss
                stats["value_loss"].append(v_loss.item())
            if cfg.bc_coef > 0:
                loss = loss + cfg.bc_coef * (mean - torch.as_tensor(
                    data["expert"][:, idx])).pow(2).mean()
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.max_grad_norm)
            optimizer.step()
            with torch.no_grad():
                stats["policy_loss"].append(pg.item())
                stats["approx_kl"].append(float(((ratio - 1) - ratio.log()).mean()))
                stats["clip_frac"].append(float(((ratio - 1).abs() > cfg.clip).float().mean()))
    return {"explained_variance": ev, **{k: float(np.mean(v)) for k, v in stats.items() if v}}


def discounted_returns(rollouts: list[Rollout], gamma: float) -> list[np.ndarray]:
    """Monte-Carlo returns per rollout, carried across consecutive rollouts of one collector
    (the last one is cut at its end): value targets for the warm start."""
    out: list[np.ndarray] = []
    carry = np.zeros(rollouts[-1].rewards.shape[1], np.float32)
    for r in reversed(rollouts):
        ret = np.zeros_like(r.rewards)
        for t in reversed(range(r.rewards.shape[0])):
            carry = r.rewards[t] + gamma * carry * (~r.dones[t])
            ret[t] = carry
        out.append(ret)
    return out[::-1]


def bc_updates(policy: SkillPolicy, optimizer: torch.optim.Optimizer,
               data: dict[str, np.ndarray], returns: np.ndarray, updates: int,
               batch_columns: int, rng: np.random.Generator, value_coef: float = 0.1,
               rare_dim: int | None = None, rare_weight: float = 1.0) -> dict:
    """`updates` gradient steps of behaviour cloning (MSE of the action mean to the expert's
    label) plus value regression on Monte-Carlo returns, each on `batch_columns` sequence
    columns drawn from (T, M) data. `rare_dim`: an action dim whose positive labels are rare
    (Navigate's stop: one step per episode), weighted by `rare_weight`."""
    m = data["starts"].shape[1]
    losses, v_losses = [], []
    ret_t = torch.as_tensor(returns)
    for _ in range(updates):
        idx = rng.choice(m, size=min(batch_columns, m), replace=False)
        mean, value = run_columns(policy, data, idx)
        label = torch.as_tensor(data["expert"][:, idx])
        err = (mean - label).pow(2)
        if rare_dim is not None:
            weight = torch.ones_like(err)
            weight[..., rare_dim] += (rare_weight - 1.0) * (label[..., rare_dim] > 0).float()
            err = err * weight
        bc = err.mean()
        v_loss = 0.5 * (value - ret_t[:, idx]).pow(2).mean()
        loss = bc + value_coef * v_loss
        optimizer.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
        optimizer.step()
        losses.append(bc.item())
        v_losses.append(v_loss.item())
    tail = max(1, updates // 5)  # the last fifth: where the round ended
    return {"bc_loss": float(np.mean(losses[-tail:])),
            "value_loss": float(np.mean(v_losses[-tail:]))}


@torch.no_grad()
def refresh_states(policy: SkillPolicy, data: dict[str, np.ndarray], n_envs: int) -> None:
    """Recomputes every column's initial LSTM state with the current policy, in place.

    Columns are chunks in collection order (rollout-major, n_envs per rollout), so chunk r + 1
    of env i continues chunk r of env i. States stored at collection time came from an older
    policy; training on them would teach the LSTM to read states it never produces itself."""
    m = data["starts"].shape[1]
    if m % n_envs:
        raise ValueError(f"{m} columns are not whole rollouts of {n_envs} envs")
    state = policy.initial_state(n_envs)
    for r in range(m // n_envs):
        idx = np.arange(r * n_envs, (r + 1) * n_envs)
        data["h0"][:, idx], data["c0"][:, idx] = state[0].numpy(), state[1].numpy()
        obs = {k: torch.as_tensor(data[k][:, idx], dtype=torch.float32)
               for k in ("depth", "sensors", "option")}
        _, _, state = policy(obs, torch.as_tensor(data["prev_actions"][:, idx]),
                             torch.as_tensor(data["starts"][:, idx]), state)
