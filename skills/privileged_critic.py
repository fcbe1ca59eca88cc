"""The asymmetric critic: PPO's value function on the simulator's privileged state.

The actor still reads only depth + sensors; the critic, which is needed only while training,
reads the full Markov state (apple, gripper, servo targets, time), so that the advantages PPO
follows are not limited by what the LSTM has managed to infer from 32x32 depth (Pinto et al.,
"Asymmetric Actor Critic for Image-Based Robot Learning", 2018)."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from when2ask_manip.task import PrivilegedState

# Index by index (base frame: x forward, y left, z up; world vectors rotated by -yaw):
#  0-2  apple - grip site          3-5  grip site - its rest position
#  6-8  apple - basin centre       9-11 the grip site's approach axis (ee_xmat's z column)
# 12-13 goal (x, y) - base (x, y)  14-15 sin, cos of (goal yaw - base yaw)
# 16-22 arm joint positions        23-29 servo targets - joint positions
# 30-32 apple velocity             33-38 grip closed, holding, apple in the grasp zone,
#                                        apple in the basin, apple on the floor, event done
# 39    steps / the option's time limit
CRITIC_STATE_DIM = 40


def critic_features(state: PrivilegedState, goal_pose: np.ndarray, time_frac: float,
                    event: bool) -> np.ndarray:
    """The critic's input (CRITIC_STATE_DIM,) float32 for one state; goal_pose (x, y, yaw)."""
    x, y, yaw = state.base_pose
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # world -> base

    def local(v: np.ndarray) -> np.ndarray:
        return rot @ np.asarray(v, dtype=np.float64)

    dyaw = goal_pose[2] - yaw
    flags = [state.grip_closed, state.holding, state.apple_in_grasp_zone, state.in_sink,
             state.on_floor, event]
    out = np.concatenate([
        local(state.apple_pos - state.ee_pos), local(state.ee_pos - state.ee_rest_pos),
        local(state.apple_pos - state.sink_center), local(state.ee_xmat[:, 2]),
        local(np.array([goal_pose[0] - x, goal_pose[1] - y, 0.0]))[:2],
        [np.sin(dyaw), np.cos(dyaw)],
        state.arm_qpos, state.arm_target - state.arm_qpos,
        local(state.apple_vel), np.asarray(flags, dtype=np.float64), [time_frac],
    ])
    return out.astype(np.float32)


class PrivilegedCritic(nn.Module):
    """MLP V(privileged state): (..., CRITIC_STATE_DIM) -> (...)."""

    def __init__(self, in_dim: int = CRITIC_STATE_DIM, hidden: int = 256) -> None:
        super().__init__()
        self.kwargs = dict(in_dim=in_dim, hidden=hidden)
        self.net = nn.Sequential(nn.Linear(in_dim, hidden), nn.Tanh(),
                                 nn.Linear(hidden, hidden), nn.Tanh(), nn.Linear(hidden, 1))
        for layer in self.net:
            if isinstance(layer, nn.Linear):
                nn.init.orthogonal_(layer.weight, np.sqrt(2) if layer.out_features > 1 else 1.0)
                nn.init.zeros_(layer.bias)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.net(state).squeeze(-1)
