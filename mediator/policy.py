"""The asking policy network (paper appendix) as an SB3 features extractor."""

from __future__ import annotations

import gymnasium as gym
import torch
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
