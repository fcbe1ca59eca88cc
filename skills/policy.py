"""The skill policy: ResNet18 on depth + sensors + last action -> 2-layer LSTM -> actor, critic."""

from __future__ import annotations

import contextlib

import gymnasium as gym
import torch
import torch.nn.functional as F
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn
from torchvision.models.resnet import BasicBlock

N_OPTIONS = 4
# Sensor dims that are positions or distances relative to a sub-goal (apple and sink relative to
# the end-effector, distances and bearings from the base, end-effector minus rest): the skills
# must resolve centimetres in them, far below the scale of the joint angles beside them.
FINE_SENSOR_DIMS = slice(11, 24)


@contextlib.contextmanager
def _onednn(enabled: bool):
    """oneDNN on or off for a block (torch.backends.mkldnn.flags also resets TF32 and warns
    about it on every call)."""
    before = torch._C._get_mkldnn_enabled()
    torch._C._set_mkldnn_enabled(enabled)
    try:
        yield
    finally:
        torch._C._set_mkldnn_enabled(before)


def _group_norm(channels: int) -> nn.GroupNorm:
    return nn.GroupNorm(max(1, channels // 16), channels)


class DepthResNet(nn.Module):
    """ResNet18 layout (BasicBlocks [2, 2, 2, 2]) with GroupNorm and `base_planes` width
    (Habitat's PointNav ResNet uses 32), on one depth channel; (B, 1, S, S) -> (B, out_dim)."""

    def __init__(self, base_planes: int = 32, input_size: int = 32) -> None:
        super().__init__()
        self.input_size = input_size
        self.stem = nn.Sequential(
            nn.Conv2d(1, base_planes, 7, stride=2, padding=3, bias=False),
            _group_norm(base_planes), nn.ReLU(inplace=True), nn.MaxPool2d(3, 2, 1))
        layers, inplanes = [], base_planes
        for k in range(4):
            planes = base_planes * 2**k
            stride = 1 if k == 0 else 2
            down = None
            if stride != 1 or inplanes != planes:
                down = nn.Sequential(nn.Conv2d(inplanes, planes, 1, stride, bias=False),
                                     _group_norm(planes))
            layers += [BasicBlock(inplanes, planes, stride, down, norm_layer=_group_norm),
                       BasicBlock(planes, planes, norm_layer=_group_norm)]
            inplanes = planes
        self.layers = nn.Sequential(*layers)
        self.out_dim = inplanes

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        if depth.shape[-1] != self.input_size:
            # Any rendered size pools down to the same policy input (256 in the full task,
            # 128 in training), so one checkpoint serves both.
            depth = F.adaptive_avg_pool2d(depth, self.input_size)
        x = self.layers(self.stem(depth))  # (B, 8*planes, S/32, S/32)
        return x.mean(dim=(2, 3))


class SkillFeatures(BaseFeaturesExtractor):
    """SB3-style extractor: depth ResNet features ++ sensor and option embedding.

    Observation dict: depth (B, S, S, 1) in [0, 1], sensors (B, 24), option (B, 4).
    fine_scale > 0 also feeds tanh(fine_scale * x) of the FINE_SENSOR_DIMS: a saturating
    magnified copy, so that a few centimetres of error move the input as much as a joint does."""

    def __init__(self, observation_space: gym.spaces.Dict, base_planes: int = 32,
                 input_size: int = 32, sensor_embed: int = 128, fine_scale: float = 0.0
                 ) -> None:
        resnet = DepthResNet(base_planes, input_size)
        n_sensors = observation_space["sensors"].shape[0]
        super().__init__(observation_space, resnet.out_dim + sensor_embed)
        self.resnet = resnet
        self.fine_scale = fine_scale
        n_fine = FINE_SENSOR_DIMS.stop - FINE_SENSOR_DIMS.start if fine_scale > 0 else 0
        n_in = n_sensors + N_OPTIONS + n_fine
        self.sensor_mlp = nn.Sequential(nn.Linear(n_in, sensor_embed), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        depth = obs["depth"].permute(0, 3, 1, 2)  # (B, 1, S, S)
        parts = [obs["sensors"], obs["option"]]
        if self.fine_scale > 0:
            parts.append(torch.tanh(self.fine_scale * obs["sensors"][:, FINE_SENSOR_DIMS]))
        return torch.cat([self.resnet(depth), self.sensor_mlp(torch.cat(parts, -1))], -1)


class SkillPolicy(nn.Module):
    """Features ++ previous-action embedding -> LSTM (2 layers) -> Gaussian actor and critic.

    Recurrent state: (h, c), each (layers, B, hidden). Sequences are time-major (T, B, ...);
    `starts` (T, B) marks the first step of an episode, where the state is zeroed."""

    def __init__(self, observation_space: gym.spaces.Dict, action_dim: int,
                 base_planes: int = 32, input_size: int = 32, hidden_size: int = 512,
                 lstm_layers: int = 2, action_embed: int = 32, log_std_init: float = -1.6,
                 fine_scale: float = 0.0) -> None:
        super().__init__()
        self.kwargs = dict(action_dim=action_dim, base_planes=base_planes,
                           input_size=input_size, hidden_size=hidden_size,
                           lstm_layers=lstm_layers, action_embed=action_embed,
                           log_std_init=log_std_init, fine_scale=fine_scale)
        self.features = SkillFeatures(observation_space, base_planes, input_size,
                                      fine_scale=fine_scale)
        self.action_dim = action_dim
        self.prev_action = nn.Linear(action_dim, action_embed)
        self.lstm = nn.LSTM(self.features.features_dim + action_embed, hidden_size, lstm_layers)
        self.actor = nn.Linear(hidden_size, action_dim)
        self.critic = nn.Linear(hidden_size, 1)
        self.log_std = nn.Parameter(torch.full((action_dim,), log_std_init))
        nn.init.orthogonal_(self.actor.weight, 0.01)
        nn.init.zeros_(self.actor.bias)

    def initial_state(self, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        shape = (self.lstm.num_layers, batch, self.lstm.hidden_size)
        return torch.zeros(shape), torch.zeros(shape)

    def forward(self, obs: dict[str, torch.Tensor], prev_action: torch.Tensor,
                starts: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor]
                ) -> tuple[torch.Tensor, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """obs[k]: (T, B, ...), prev_action (T, B, A), starts (T, B) ->
        mean (T, B, A), value (T, B), final state."""
        T, B = starts.shape
        flat = {k: v.reshape(T * B, *v.shape[2:]) for k, v in obs.items()}
        keep = (1.0 - starts.float()).unsqueeze(-1)  # (T, B, 1)
        x = torch.cat([self.features(flat).reshape(T, B, -1),
                       self.prev_action(prev_action * keep)], -1)
        h, c = state
        # One fused LSTM call per segment between time steps where some episode starts (the
        # state is zeroed there, per env); a per-step loop would cost ~3x in training.
        cuts = [0, *(torch.nonzero(starts[1:].any(dim=1)).flatten() + 1).tolist(), T]
        outs = []
        # oneDNN's LSTM pays off on training sequences (T = 64: ~1.5x faster than the native
        # kernel here) but costs 1.6-3x on the single steps of acting (measured on 2 cores).
        with _onednn(enabled=T > 1):
            for a, b in zip(cuts[:-1], cuts[1:], strict=False):
                m = keep[a].unsqueeze(0)  # (1, B, 1)
                out, (h, c) = self.lstm(x[a:b], (h * m, c * m))
                outs.append(out)
        out = torch.cat(outs, 0)  # (T, B, hidden)
        return self.actor(out), self.critic(out).squeeze(-1), (h, c)

    def distribution(self, mean: torch.Tensor) -> torch.distributions.Normal:
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean))
