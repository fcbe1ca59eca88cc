"""The asking policy's PPO: one config for every task's trainer, and the SB3 model built from it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.config_args import check_fields, setting

ENT_SCHEDULES = ("constant", "linear")


@dataclass(frozen=True)
class PPOConfig:
    """PPO's settings (SB3's PPO; the defaults are the project's runs', n_epochs below SB3's)."""

    n_steps: int = setting(128, low=1)  # rollout length per env
    batch_size: int = setting(256, low=1)  # PPO minibatch
    n_epochs: int = setting(4, low=1)  # passes per rollout (SB3's 10: updates were 80 % of a run)
    lr: float = setting(3e-4, low=0)  # Adam learning rate
    ent_coef: float = setting(0.01, low=0)  # entropy bonus
    # constant: ent_coef throughout; linear: from ent_coef to 0 at the run's total steps, so
    # that the policy may sharpen towards the deterministic one that is evaluated
    ent_schedule: str = setting("constant", choices=ENT_SCHEDULES)
    # discount: a Pick&Place episode runs ~500 mediator steps, and 0.99 ** 300 = 0.05 of a
    # time-out 300 steps ahead reaches a decision now
    gamma: float = setting(0.99, low=0, high=1)
    gae_lambda: float = setting(0.95, low=0, high=1)  # GAE's bias-variance trade-off
    # a fresh asking policy's logit of ask over keep (0: SB3's near-even start); e.g. 3 starts
    # it asking at 95 % of its decisions, so that under keep_unless_changed its argmax is
    # OnChange's rule and PPO learns where not to act on a change (a warm start)
    ask_bias: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self)


def entropy_schedule(config: PPOConfig, total_steps: int):
    """step -> the entropy coefficient of the update after `step` steps; None for a constant
    one, which PPO keeps as it was built."""
    if config.ent_schedule == "constant":
        return None
    return lambda step: config.ent_coef * max(0.0, 1.0 - step / total_steps)


def make_ppo(venv, config: PPOConfig, seed: int, policy_kwargs: dict, out: Path):
    """A fresh SB3 PPO of the asking policy on `venv` (TensorBoard logs under out/tb); where
    the observation marks forced decisions (MediatorConfig.mark_forced), its policy learns
    from the free ones alone (DecisionMaskedPolicy)."""
    from stable_baselines3 import PPO

    from when2ask_manip.mediator.policy import DecisionMaskedPolicy
    from when2ask_manip.mediator.protocol import ASK, NOT_ASK

    if config.ask_bias and getattr(venv.action_space, "n", None) != 2:
        raise ValueError(f"ask_bias={config.ask_bias!r} needs the ask/keep action (Discrete(2)); "
                         f"this env's action space is {venv.action_space} (mode 'options', "
                         "Never, picks options): use ask_bias=0")
    policy = DecisionMaskedPolicy if "forced" in venv.observation_space.spaces else \
        "MultiInputPolicy"
    model = PPO(policy, venv, n_steps=config.n_steps, batch_size=config.batch_size,
                n_epochs=config.n_epochs, learning_rate=config.lr, ent_coef=config.ent_coef,
                gamma=config.gamma, gae_lambda=config.gae_lambda, seed=seed,
                policy_kwargs=policy_kwargs, tensorboard_log=str(out / "tb"), device="cpu",
                verbose=0)
    if config.ask_bias:
        import torch

        with torch.no_grad():  # the action head's two logits: (keep, ask)
            bias = model.policy.action_net.bias
            bias[ASK] += config.ask_bias / 2
            bias[NOT_ASK] -= config.ask_bias / 2
    return model
