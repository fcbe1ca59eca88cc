"""Self-describing skill checkpoints: save, quantise, and `load_skill` / `load_skill_policy`."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from when2ask_manip.atomic import torch_save_atomic
from when2ask_manip.checkpoint_io import read_checkpoint
from when2ask_manip.options import Option
from when2ask_manip.skills.learned import ComposedSkillPolicy, LearnedSkill
from when2ask_manip.skills.policy import SkillPolicy
from when2ask_manip.skills.skill_env import SKILL_OPTIONS, skill_action_index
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


def build_policy(skill: str, definitions: str = "benchmark", **model_kwargs) -> SkillPolicy:
    """A fresh skill network (its action size from the skill's definitions, unless given)."""
    kwargs = {"input_size": 32, **model_kwargs}
    kwargs.setdefault("action_dim", len(skill_action_index(skill, definitions=definitions)))
    return SkillPolicy(observation_space(kwargs["input_size"]), **kwargs)


_ACTION_PARAMS = {"prev_action.weight": 1, "actor.weight": 0, "actor.bias": 0, "log_std": 0}


def widen_actions(weights: dict[str, torch.Tensor], skill: str, old_dim: int, new_dim: int,
                  fresh: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A skill network's weights for more action dims (an arm-only Pick or Place made to
    drive the base too): each of its action dims keeps its weights at the env dim it drives
    (prev-action inputs, actor outputs, log sigma); the new dims keep `fresh`'s (a new
    network's own initialisation), so the widened policy acts as the old one with the base
    near still."""
    old_index = skill_action_index(skill, old_dim)
    new_index = skill_action_index(skill, new_dim)
    if not set(old_index) <= set(new_index):
        raise ValueError(f"a {skill} network with {old_dim} actions cannot be widened to "
                         f"{new_dim}: it drives env dims {old_index}, the new one {new_index}")
    at = [new_index.index(i) for i in old_index]
    out = dict(weights)
    for name, axis in _ACTION_PARAMS.items():
        wide = fresh[name].clone()
        wide.index_copy_(axis, torch.tensor(at), weights[name])
        out[name] = wide
    return out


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
    # The rendered depth side it was trained on (its policy block-averages it to input_size):
    # the render size is the checkpoint's to state, not its host's to guess.
    # (config: a TrainSkillConfig dict, its env nested, or an older flat one)
    depth_size = int(config.get("env", config).get("depth_size", policy.kwargs["input_size"]))
    return {"format_version": FORMAT_VERSION, "kind": KIND, "skill": skill,
            "depth_size": depth_size,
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


def load_skill_policy(path: Path) -> tuple[SkillPolicy | ComposedSkillPolicy, dict]:
    """Rebuilds the policy from a checkpoint (int8, fp16 or fp32 weights), without the
    trainer; a composed checkpoint (composed_payload) gives a ComposedSkillPolicy."""
    path = Path(path)
    payload = read_checkpoint(path, KIND, FORMAT_VERSION, "skill")
    if "composed" in payload:  # the two files it names, beside it
        parts = {k: read_checkpoint(path.parent / name, KIND, FORMAT_VERSION, "skill")
                 for k, name in payload["composed"].items()}
        return ComposedSkillPolicy(_policy_of(parts["drive"]), _policy_of(parts["arm"]),
                                   payload["skill"]), payload
    return _policy_of(payload), payload


def _policy_of(payload: dict) -> SkillPolicy:
    policy = build_policy(payload["skill"], **payload["model_kwargs"])
    policy.load_state_dict(_dequantize(payload))
    policy.eval()
    return policy


def composed_payload(drive: Path, arm: Path, git_sha: str) -> dict:
    """A mobile Pick or Place checkpoint that names a Navigate checkpoint (the drive) and an
    arm-only Pick or Place (the arm), both in the folder it is saved to (their weights are
    not copied): skills.learned.ComposedSkillPolicy. It reads depth as the arm does."""
    parts = {"drive": read_checkpoint(drive, KIND, FORMAT_VERSION, "skill"),
             "arm": read_checkpoint(arm, KIND, FORMAT_VERSION, "skill")}
    if parts["drive"]["skill"] != "navigate" or parts["arm"]["skill"] not in ("pick", "place") \
            or any("composed" in p for p in parts.values()):
        raise ValueError(f"a composed skill takes a navigate and a pick or place checkpoint, "
                         f"not {parts['drive']['skill']!r} and {parts['arm']['skill']!r}")
    composed = ComposedSkillPolicy(_policy_of(parts["drive"]), _policy_of(parts["arm"]),
                                   parts["arm"]["skill"])
    return {"format_version": FORMAT_VERSION, "kind": KIND, "skill": parts["arm"]["skill"],
            "depth_size": skill_depth_size(parts["arm"]), "model_kwargs": composed.kwargs,
            "composed": {"drive": Path(drive).name, "arm": Path(arm).name},
            "config": {"definitions": "habitat"}, "step": None, "git_sha": git_sha}


def skill_depth_size(payload: dict) -> int:
    """The rendered depth side a skill checkpoint was trained on (older files: from the
    training config)."""
    if "depth_size" in payload:
        return int(payload["depth_size"])
    config = payload.get("config", {})
    return int(config.get("env", config).get("depth_size", payload["model_kwargs"]["input_size"]))


def check_render_size(render: int, payload: dict, path: object = "the checkpoint") -> None:
    """A skill reads its input size, block-averaged from the render; a render that is not a
    multiple of it is an error naming both sizes (and the size it was trained on)."""
    size = int(payload["model_kwargs"]["input_size"])
    if isinstance(render, bool) or not isinstance(render, int) or render <= 0 or render % size:
        trained = skill_depth_size(payload)
        raise ValueError(f"depth_size={render!r} does not suit the {payload['skill']} skill of "
                         f"{path}: it reads {size}x{size} depth block-averaged from the render "
                         f"(trained on {trained}x{trained}); use a multiple of {size}")


def load_skill(path: Path, option: Option | None = None, deterministic: bool = True
               ) -> LearnedSkill:
    """A LearnedSkill from a checkpoint; `option` picks the target of a Navigate checkpoint
    (default: the skill's first option)."""
    policy, payload = load_skill_policy(path)
    skill = payload["skill"]
    return LearnedSkill(policy, skill, option or SKILL_OPTIONS[skill][0], deterministic)
