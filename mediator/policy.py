"""The asking policy network (paper appendix) as an SB3 features extractor; its masked policy."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class AskingFeatures(BaseFeaturesExtractor):
    """Three conv layers on the stacked depth frames, one MLP layer on the stacked sensors, the
    current option and (optional) its status; their concatenation is the features (SB3's
    policy then adds the two MLP layers to the ask / not-ask logits and the value head)."""

    def __init__(self, observation_space: gym.spaces.Dict, features_dim: int = 256,
                 sensor_dim: int = 128) -> None:
        super().__init__(observation_space, features_dim)
        frames, size, _ = observation_space["depth"].shape
        self.cnn = nn.Sequential(  # (B, frames, S, S) -> (B, flat)
            nn.Conv2d(frames, 32, 5, stride=2, padding=2), nn.ReLU(),  # S/2
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),  # S/4
            nn.Conv2d(64, 64, 3, stride=2, padding=1), nn.ReLU(),  # S/8
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.cnn(torch.zeros(1, frames, size, size)).shape[1]
        # The vector inputs, in this order: sensors, option one-hot, and (if the env gives
        # them) the option's status and the facts; columns appended last keep older weights'
        # layout.
        self.vector_keys = [k for k in ("sensors", "option", "status", "facts")
                            if k in observation_space.spaces]
        n_vector = sum(observation_space[k].shape[0] for k in self.vector_keys)
        self.vector = nn.Sequential(nn.Linear(n_vector, sensor_dim), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(flat + sensor_dim, features_dim), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        image = self.cnn(obs["depth"])  # (B, flat)
        vector = self.vector(torch.cat([obs[k] for k in self.vector_keys], dim=1))  # (B, 128)
        return self.head(torch.cat([image, vector], dim=1))  # (B, features_dim)


POLICY_KWARGS = {"features_extractor_class": AskingFeatures,
                 "features_extractor_kwargs": {"features_dim": 256},
                 "net_arch": {"pi": [64, 64], "vf": [64, 64]}}


class DecisionMaskedPolicy(MultiInputActorCriticPolicy):
    """SB3's actor-critic with the forced decisions pinned: where obs["forced"] is 1 (the
    mediator asks, or keeps, whatever the policy says), the logits are zero whatever the
    weights, so those steps add nothing to PPO's policy loss or its entropy bonus (their
    probability ratio is 1 and their gradient 0); the value head still learns from every step.
    Under keep_unless_changed about 98 % of steps are forced (docs/learner.md), and their
    advantages, unrelated to the action, would otherwise drown the free decisions' signal."""

    def _distribution(self, obs: dict[str, torch.Tensor], latent_pi: torch.Tensor):
        logits = self.action_net(latent_pi)  # (B, n_actions)
        forced = obs["forced"].reshape(-1, 1) > 0.5  # (B, 1)
        logits = torch.where(forced, torch.zeros_like(logits), logits)
        return self.action_dist.proba_distribution(action_logits=logits)

    def _latents(self, obs: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        if not self.share_features_extractor:
            raise ValueError("DecisionMaskedPolicy needs share_features_extractor=True")
        return self.mlp_extractor(self.extract_features(obs))  # (B, 64) each

    def forward(self, obs, deterministic: bool = False):
        latent_pi, latent_vf = self._latents(obs)
        dist = self._distribution(obs, latent_pi)
        actions = dist.get_actions(deterministic=deterministic)
        log_prob = dist.log_prob(actions)
        return actions.reshape((-1, *self.action_space.shape)), self.value_net(latent_vf), \
            log_prob

    def evaluate_actions(self, obs, actions: torch.Tensor):
        latent_pi, latent_vf = self._latents(obs)
        dist = self._distribution(obs, latent_pi)
        return self.value_net(latent_vf), dist.log_prob(actions), dist.entropy()

    def get_distribution(self, obs):
        latent_pi, _ = self._latents(obs)
        return self._distribution(obs, latent_pi)
