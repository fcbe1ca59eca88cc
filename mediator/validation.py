"""Held-out validation during training: the argmax asking policy on training specs that
training never draws (model selection stays off the test specs)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from when2ask_manip.mediator.checkpoint import SB3AskingPolicy
from when2ask_manip.mediator.evaluate import Reset, summarize_episodes
from when2ask_manip.specs import SPLIT_SIZES

VAL_SPECS = 100  # the last training specs (900-999) are held out when validation is on
TRAIN_SPEC_POOL = SPLIT_SIZES["train"] - VAL_SPECS  # what training draws from then
VAL_SEED = 50_000  # validation episode k: reset seed VAL_SEED + k (no test or training seed)


def validation_schedule(episodes: int) -> list[Reset]:
    """Episode k: reset seed VAL_SEED + k on held-out training spec TRAIN_SPEC_POOL + k mod
    VAL_SPECS, the same episodes at every validation and in every run."""
    return [(VAL_SEED + k, {"spec_index": TRAIN_SPEC_POOL + k % VAL_SPECS})
            for k in range(episodes)]


class HeldOutValidation:
    """Calls model -> {stage1..3, interactions, episodes}: the policy's most likely action
    (as the authors evaluate their mediator) on `episodes` validation episodes, in an engine
    of its own built at the first call (`make_env(mediator_config)`: the training MDP with
    every training spec allowed, so that the held-out ones can be named)."""

    def __init__(self, make_env: Callable, mediator, episodes: int) -> None:
        self.make_env, self.episodes = make_env, episodes
        self.mediator = replace(mediator, spec_pool=0)
        self.env = None

    def __call__(self, model) -> dict:
        if self.env is None:
            self.env = self.make_env(self.mediator)
        space = model.policy.observation_space
        meta = {"observation_shapes": {k: list(s.shape) for k, s in space.spaces.items()},
                "n_actions": int(model.action_space.n), "config": {}}
        policy = SB3AskingPolicy(model.policy, meta, deterministic=True)
        records = self.env.run_episodes(policy, validation_schedule(self.episodes))
        s = summarize_episodes(records)
        return {"episodes": len(records),
                **{f"stage{i}": s[f"stage{i}_success"]["mean"] for i in (1, 2, 3)},
                "interactions": s["interactions"]["mean"]}

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None
