"""Self-describing skill checkpoints, `load_skill`, and LearnedSkill (a policy behind Skill)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from skills.base import Skill
from skills.policy import SkillPolicy
from skills.rollout import pool_depth
from skills.skill_env import SKILL_ACTION_INDEX, SKILL_OPTIONS, option_one_hot, to_env_action
from when2ask_manip.atomic import torch_save_atomic
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.task import SENSOR_DIM

FORMAT_VERSION = 1
KIND = "when2ask_skill_policy"


def observation_space(input_size: int) -> gym.spaces.Dict:
    """The policy's observation space (depth already pooled to its input size)."""
    return gym.spaces.Dict({
        "depth": gym.spaces.Box(0.0, 1.0, (input_size, input_size, 1), np.float32),
        "sensors": gym.spaces.Box(-10.0, 10.0, (SENSOR_DIM,), np.float32),
        "option": gym.spaces.Box(0.0, 1.0, (len(Option),), np.float32),
    })


def build_policy(skill: str, **model_kwargs) -> SkillPolicy:
    kwargs = {"input_size": 32, **model_kwargs}
    kwargs.setdefault("action_dim", len(SKILL_ACTION_INDEX[skill]))
    return SkillPolicy(observation_space(kwargs["input_size"]), **kwargs)


def skill_payload(policy: SkillPolicy, skill: str, config: dict, step: int, git_sha: str,
                  weights: str = "fp32", extra: dict | None = None) -> dict:
    """A dict of plain values, loadable with torch.load(weights_only=True).

    weights: "fp32", "fp16", or "int8" (large matrices as int8 with one fp32 scale per output
    row, the rest fp16: ~1 byte per parameter, for shipping)."""
    if weights not in ("fp32", "fp16", "int8"):
        raise ValueError(f"weights={weights!r} is not allowed; use 'fp32', 'fp16' or 'int8'")
    state, scales = {}, {}
    for k, v in policy.state_dict().items():
        v = v.detach().clone()
        if v.is_floating_point() and weights != "fp32":
            if weights == "int8" and v.dim() >= 2 and v.numel() >= 4096:
                rows = v.reshape(v.shape[0], -1)
                scale = rows.abs().amax(dim=1).clamp_min(1e-12) / 127.0
                state[k] = torch.round(rows / scale[:, None]).to(torch.int8).reshape(v.shape)
                scales[k] = scale.float()
                continue
            v = v.half()
        state[k] = v
    return {"format_version": FORMAT_VERSION, "kind": KIND, "skill": skill,
            "model_kwargs": dict(policy.kwargs), "state_dict": state, "weights": weights,
            "int8_scales": scales, "config": config, "step": step, "git_sha": git_sha,
            **(extra or {})}


def _dequantize(payload: dict) -> dict[str, torch.Tensor]:
    scales = payload.get("int8_scales", {})
    out = {}
    for k, v in payload["state_dict"].items():
        if k in scales:
            shape = v.shape
            v = (v.reshape(shape[0], -1).float() * scales[k][:, None]).reshape(shape)
        out[k] = v.float() if v.is_floating_point() else v
    return out


def save_skill(path: Path, payload: dict) -> None:
    torch_save_atomic(Path(path), payload)


def load_skill_policy(path: Path) -> tuple[SkillPolicy, dict]:
    """Rebuilds the policy from a checkpoint (fp16 or fp32 weights), without the trainer."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"skill checkpoint {path} does not exist")
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if payload.get("kind") != KIND or payload.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path} is not a skill checkpoint (kind={payload.get('kind')!r}, "
                         f"format_version={payload.get('format_version')!r}; expected "
                         f"{KIND!r}, {FORMAT_VERSION})")
    policy = build_policy(payload["skill"], **payload["model_kwargs"])
    policy.load_state_dict(_dequantize(payload))
    policy.eval()
    return policy, payload


class LearnedSkill(Skill):
    """A trained skill policy run step by step with its recurrent state; reads only `obs`."""

    def __init__(self, policy: SkillPolicy, skill: str, option: Option,
                 deterministic: bool = True) -> None:
        if option not in SKILL_OPTIONS[skill]:
            raise ValueError(f"the {skill} skill runs {[o.value for o in SKILL_OPTIONS[skill]]}, "
                             f"not {option.value}")
        super().__init__(option)
        self.policy, self.skill, self.deterministic = policy, skill, deterministic
        self.reset(None)

    def reset(self, env: PickPlaceEnv | None) -> None:
        self._state = self.policy.initial_state(1)
        self._prev = torch.zeros(1, 1, self.policy.action_dim)
        self._start = torch.ones(1, 1, dtype=torch.bool)

    @torch.no_grad()
    def act(self, obs: dict[str, np.ndarray], env: PickPlaceEnv | None = None) -> np.ndarray:
        a = self.act_skill(obs)
        return to_env_action(self.skill, a, bool(obs["sensors"][10] > 0.5))

    @torch.no_grad()
    def act_skill(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The skill's own action dims, (A,)."""
        size = self.policy.kwargs["input_size"]
        x = {"depth": torch.as_tensor(pool_depth(obs["depth"], size), dtype=torch.float32),
             "sensors": torch.as_tensor(obs["sensors"], dtype=torch.float32),
             "option": torch.as_tensor(option_one_hot(self.option))}
        x = {k: v[None, None] for k, v in x.items()}
        mean, _, self._state = self.policy(x, self._prev, self._start, self._state)
        act = mean if self.deterministic else self.policy.distribution(mean).sample()
        act = act.clamp(-1.0, 1.0)
        self._prev = act
        self._start = torch.zeros(1, 1, dtype=torch.bool)
        return act[0, 0].numpy().astype(np.float64)


def load_skill(path: Path, option: Option | None = None, deterministic: bool = True
               ) -> LearnedSkill:
    """A LearnedSkill from a checkpoint; `option` picks the target of a Navigate checkpoint
    (default: the skill's first option)."""
    policy, payload = load_skill_policy(path)
    skill = payload["skill"]
    return LearnedSkill(policy, skill, option or SKILL_OPTIONS[skill][0], deterministic)
