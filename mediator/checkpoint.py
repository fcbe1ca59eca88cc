"""Self-describing checkpoints of the mediator's PPO policies: When2Ask's asking policy and the
Never baseline's option policy."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from when2ask_manip.atomic import torch_save_atomic
from when2ask_manip.checkpoint_io import read_checkpoint
from when2ask_manip.mediator.baselines import AskingPolicy

FORMAT_VERSION = 1
KIND = "when2ask_asking_policy"


def save_asking_policy(policy, path: Path, config: dict, step: int, git_sha: str) -> None:
    """A dict of plain values (fp16 weights), loadable with torch.load(weights_only=True)."""
    space = policy.observation_space
    # SB3 lists a shared features extractor under three names; convert each tensor once so
    # the copies stay one storage in the file.
    halves: dict[int, torch.Tensor] = {}
    state = {}
    for k, v in policy.state_dict().items():
        if v.is_floating_point():
            v = halves.setdefault(v.data_ptr(), v.half())
        state[k] = v
    payload = {
        "format_version": FORMAT_VERSION, "kind": KIND,
        "state_dict": state,
        "observation_shapes": {k: list(s.shape) for k, s in space.spaces.items()},
        "features_dim": policy.features_extractor.features_dim,
        # which network reads the observation: AskingFeatures (depth) or GridAskingFeatures
        "extractor": type(policy.features_extractor).__name__,
        "net_arch": {k: list(v) for k, v in policy.net_arch.items()},
        "n_actions": int(policy.action_space.n),  # 2: {keep, ask}; 4: the options (Never)
        "config": config, "step": step, "git_sha": git_sha,
    }
    torch_save_atomic(Path(path), payload)


def load_asking_policy(path: Path):
    """Rebuilds the SB3 actor-critic from a checkpoint, without the training script."""
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    from when2ask_manip.mediator.frame_policy import GridAskingFeatures
    from when2ask_manip.mediator.policy import AskingFeatures

    payload = read_checkpoint(Path(path), KIND, FORMAT_VERSION, "when2ask asking-policy")
    extractors = {c.__name__: c for c in (AskingFeatures, GridAskingFeatures)}
    name = payload.get("extractor", "AskingFeatures")  # files before it was recorded: depth
    if name not in extractors:
        raise ValueError(f"{path}: extractor {name!r} is not one of {sorted(extractors)}")
    shapes = payload["observation_shapes"]
    space = gym.spaces.Dict({
        k: gym.spaces.Box(-10.0 if k == "sensors" else 0.0, 10.0 if k == "sensors" else 1.0,
                          tuple(v), np.float32) for k, v in shapes.items()})
    policy = MultiInputActorCriticPolicy(
        space, gym.spaces.Discrete(payload.get("n_actions", 2)), lr_schedule=lambda _: 0.0,
        net_arch=payload["net_arch"], features_extractor_class=extractors[name],
        features_extractor_kwargs={"features_dim": payload["features_dim"]})
    policy.load_state_dict({k: v.float() if v.is_floating_point() else v
                            for k, v in payload["state_dict"].items()})
    policy.eval()
    return policy, payload


def _mediator_config(payload: dict) -> dict:
    """The MediatorConfig dict a policy was trained in: nested in its run's config, or (older
    files) its run's config itself, flat."""
    config = payload.get("config", {})
    return config.get("mediator", config)


def reads_option_status(payload: dict) -> bool:
    """Whether a policy (of any task) was trained with the option's status in its input."""
    return "status" in payload["observation_shapes"]


def reads_facts(payload: dict) -> bool:
    """Whether a policy (of any task) was trained with the translator's facts in its input."""
    return "facts" in payload["observation_shapes"]


def mediator_sizes(payload: dict) -> dict[str, int | bool]:
    """The MediatorConfig observation fields a policy was trained with: its frames' side, the
    render the skills read (0: the same), whether it reads the option's status and the
    translator's facts, and its decision settings (decision_settings)."""
    return {"depth_size": int(payload["observation_shapes"]["depth"][1]),
            "render_size": int(_mediator_config(payload).get("render_size", 0)),
            "option_status": reads_option_status(payload),
            "fact_input": reads_facts(payload),
            **decision_settings(payload)}


def decision_settings(payload: dict) -> dict[str, bool | int]:
    """How a policy (of any task) was trained to decide: only where the facts changed
    (keep_unless_changed) or every N steps with a change pending (decide_every), and with its
    forced decisions marked (mark_forced)."""
    mediator = _mediator_config(payload)
    return {"mark_forced": "forced" in payload["observation_shapes"],
            "keep_unless_changed": bool(mediator.get("keep_unless_changed", False)),
            "decide_every": int(mediator.get("decide_every", 0))}


class SB3AskingPolicy(AskingPolicy):
    """An SB3 actor-critic as an asking policy. By default it samples its action (seeded per
    episode), as during training; deterministic=True takes the most likely action instead.
    `meta` describes what it was trained on (observation shapes, config)."""

    name = "sb3"

    def __init__(self, policy, meta: dict, deterministic: bool = False) -> None:
        self.policy, self.meta = policy, meta
        self.deterministic = deterministic
        self._generators: dict[int, torch.Generator] = {}

    def reset(self, seed: int | None = None, slot: int = 0) -> None:
        if seed is not None:
            self._generators[slot] = torch.Generator().manual_seed(seed)

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        return self.act_batch({k: np.asarray(v)[None] for k, v in obs.items()}, [info],
                              [slot])[0]

    @torch.no_grad()
    def act_batch(self, obs: dict[str, np.ndarray], infos: list[dict], slots: list[int]
                  ) -> list[int]:
        """One forward over the batch; each slot samples with its own generator."""
        x = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in obs.items()}
        probs = self.policy.get_distribution(x).distribution.probs  # (B, n_actions)
        if self.deterministic:
            return [int(a) for a in probs.argmax(dim=1)]
        out = []
        for i, s in enumerate(slots):
            g = self._generators.setdefault(s, torch.Generator().manual_seed(0))
            out.append(int(torch.multinomial(probs[i], 1, generator=g)))
        return out


class WhenToAskMediator(SB3AskingPolicy):
    """The learned asking policy (When2Ask), from its self-describing checkpoint."""

    name = "when2ask"

    def __init__(self, path: Path, deterministic: bool = False) -> None:
        super().__init__(*load_asking_policy(path), deterministic)
        self.path = Path(path)


class SB3Mediator(SB3AskingPolicy):
    """A user's asking policy: a stable-baselines3 PPO `.zip` trained on the mediator env (its
    actions keep / ask), run through the same protocol as the built-in methods."""

    name = "sb3"

    def __init__(self, path: Path, deterministic: bool = False) -> None:
        from stable_baselines3 import PPO

        try:
            model = PPO.load(str(path), device="cpu")
        except Exception as err:  # a foreign zip, a missing custom class, a truncated file
            raise ValueError(f"{path}: not a stable-baselines3 PPO file this install can load "
                             f"({type(err).__name__}: {err})") from err
        space = model.observation_space
        if not isinstance(space, gym.spaces.Dict) or "depth" not in space.spaces or \
                getattr(model.action_space, "n", None) != 2:
            raise ValueError(f"{path}: a policy over {space} with actions {model.action_space}"
                             "; an asking policy reads the mediator's Dict observation and "
                             "takes Discrete(2) (keep, ask)")
        meta = {"observation_shapes": {k: list(s.shape) for k, s in space.spaces.items()},
                "n_actions": 2, "config": {}}
        super().__init__(model.policy.eval(), meta, deterministic)
        self.name = f"sb3:{Path(path).stem}"


class NeverMediator(WhenToAskMediator):
    """The Never baseline: a PPO policy that picks the option itself from the same stacked
    observations and never consults the LLM (run it in MediatorEnv mode "options")."""

    name = "never"

    def __init__(self, path: Path, deterministic: bool = False) -> None:
        super().__init__(path, deterministic)
        if self.meta.get("n_actions", 2) != 4:
            raise ValueError(f"{path} is an asking policy, not a Never option policy")


def init_weights(policy, source: str | Path) -> None:
    """Copies a trained policy's weights into `policy` (a fresh SB3 actor-critic): tensors of
    the same shape as they are; a 2-D weight with more input columns here (inputs appended
    after the source's, as AskingFeatures appends the option status) gets the source's columns
    and zeros for the new ones, so the start behaves as the source policy does."""
    source = Path(source)
    if not source.is_file():
        raise ValueError(f"init_from={str(source)!r}: no such file; give an asking_policy.pt "
                         "or a stable-baselines3 PPO .zip")
    if source.suffix == ".zip":
        from stable_baselines3 import PPO

        src = PPO.load(str(source), device="cpu").policy.state_dict()
    else:
        src = load_asking_policy(source)[0].state_dict()
    dst = policy.state_dict()
    for key, value in dst.items():
        old = src.get(key)
        if old is None:
            raise ValueError(f"init_from={str(source)!r} has no {key!r}; it is not a policy "
                             "of this architecture")
        if old.shape == value.shape:
            dst[key] = old.to(value.dtype)
        elif old.dim() == 2 and value.dim() == 2 and old.shape[0] == value.shape[0] and \
                old.shape[1] < value.shape[1]:
            widened = torch.zeros_like(value)
            widened[:, :old.shape[1]] = old
            dst[key] = widened
        else:
            raise ValueError(f"init_from={str(source)!r}: {key} has shape {tuple(old.shape)}, "
                             f"this policy {tuple(value.shape)}")
    policy.load_state_dict(dst)
