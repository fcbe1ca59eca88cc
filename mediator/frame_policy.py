"""The asking policy network for tasks whose frames are small images (MiniGrid's, any
MediatorTask's; paper appendix: three conv layers on the latest frame and the differences
between consecutive frames, then MLP layers)."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn


class GridAskingFeatures(BaseFeaturesExtractor):
    """obs["frames"] (B, F * C, H, W), F frames oldest first -> the latest frame and the F - 1
    differences between consecutive frames (the paper computes the difference "to ask only
    when there are noticeable changes"), three 3x3 conv layers; the option one-hot, status and
    (fact_input) the facts now and at the last ask through one linear layer; their
    concatenation through one more to `features_dim`."""

    def __init__(self, observation_space: gym.spaces.Dict, features_dim: int = 128,
                 channels: int = 4) -> None:
        super().__init__(observation_space, features_dim)
        stacked, height, width = observation_space["frames"].shape
        if stacked % channels:
            raise ValueError(f"frames has {stacked} channels, not a multiple of {channels}")
        self.channels = channels
        self.cnn = nn.Sequential(  # (B, F * C, H, W) -> (B, 32 * H * W)
            nn.Conv2d(stacked, 32, 3, padding=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, padding=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, padding=1), nn.ReLU(),
            nn.Flatten(),
        )
        self.vector_keys = [k for k in ("option", "status", "facts")
                            if k in observation_space.spaces]
        n_vector = sum(observation_space[k].shape[0] for k in self.vector_keys)
        self.vector = nn.Sequential(nn.Linear(n_vector, 64), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(32 * height * width + 64, features_dim), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        frames = obs["frames"]
        b, stacked, h, w = frames.shape
        f = frames.view(b, stacked // self.channels, self.channels, h, w)
        diffs = (f[:, 1:] - f[:, :-1]).reshape(b, -1, h, w)  # (B, (F - 1) * C, H, W)
        image = self.cnn(torch.cat([f[:, -1], diffs], dim=1))
        vector = self.vector(torch.cat([obs[k] for k in self.vector_keys], dim=1))
        return self.head(torch.cat([image, vector], dim=1))  # (B, features_dim)


GRID_POLICY_KWARGS = {"features_extractor_class": GridAskingFeatures,
                      "features_extractor_kwargs": {"features_dim": 128},
                      "net_arch": {"pi": [64], "vf": [64]}}
