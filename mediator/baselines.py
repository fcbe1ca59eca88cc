"""Asking policies behind one interface: the rule baselines (Hard-coded, Always, Random,
OnChange) and their registry, RULES (the learned ones load in mediator/checkpoint.py)."""

from __future__ import annotations

import abc
from collections.abc import Callable

import numpy as np

from when2ask_manip.mediator.protocol import ASK, NOT_ASK


class AskingPolicy(abc.ABC):
    """Decides, from the mediator's observation and last info, whether to ask the planner.

    One policy object serves many envs at once (the rollout engine's slots): `reset(seed,
    slot)` starts slot's episode and `act_batch` decides for several slots together; a
    random policy keeps one generator per slot, so an episode's draws do not depend on
    which other episodes run beside it."""

    name = "policy"

    def reset(self, seed: int | None = None, slot: int = 0) -> None:  # noqa: B027
        """Called at every episode start; stateless policies need nothing."""

    @abc.abstractmethod
    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        """0 = keep the current option, 1 = ask."""

    def act_batch(self, obs: dict[str, np.ndarray], infos: list[dict], slots: list[int]
                  ) -> list[int]:
        """obs[k]: (B, ...) for the B envs `slots` -> one action each."""
        return [self.act({k: v[i] for k, v in obs.items()}, infos[i], s)
                for i, s in enumerate(slots)]


class HardCodedMediator(AskingPolicy):
    """Asks only when the current option's termination test fires (or no option is running).
    A time limit that passes ends the episode, as in the paper, so there is nothing to ask."""

    name = "hardcoded"

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        return ASK if info.get("option") is None or info.get("option_done") else NOT_ASK


class AlwaysMediator(AskingPolicy):
    """Asks at every step."""

    name = "always"

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        return ASK


class RandomMediator(AskingPolicy):
    """Asks with probability p at every step (seeded per episode)."""

    name = "random"

    def __init__(self, p: float = 0.5, seed: int = 0) -> None:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p={p!r}; it must lie in [0, 1]")
        self.p = p
        self._seed = seed
        self._rngs: dict[int, np.random.Generator] = {}

    def reset(self, seed: int | None = None, slot: int = 0) -> None:
        if seed is not None:
            self._rngs[slot] = np.random.default_rng(seed)

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        rng = self._rngs.setdefault(slot, np.random.default_rng(self._seed))
        return ASK if rng.random() < self.p else NOT_ASK


class OnChangeMediator(AskingPolicy):
    """Asks when the running option's termination test fires (as Hard-coded) and whenever the
    translator's facts (info["facts"]) differ from the facts at its last ask: the cheap
    event-triggered rule a learned asking policy must beat. Facts compare as a set (their
    order carries no meaning)."""

    name = "onchange"

    def __init__(self) -> None:
        self._asked_at: dict[int, frozenset[str]] = {}

    def reset(self, seed: int | None = None, slot: int = 0) -> None:
        self._asked_at.pop(slot, None)

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        if "facts" not in info:
            raise ValueError("onchange reads info['facts'] (the translator's facts), which "
                             "this env's info lacks")
        facts = frozenset(info["facts"])
        if (info.get("option") is None or info.get("option_done")
                or self._asked_at.get(slot) != facts):
            self._asked_at[slot] = facts
            return ASK
        return NOT_ASK


RANDOM_ASK_PROB = 0.5  # the Random baseline's chance to ask at each step
# The rule baselines by method name, in Table 2's order: (seed) -> a fresh policy. A new
# baseline is its class above and one line here: the method registry (evaluate, the demo, both
# tasks), the best-of row and the MiniGrid table take their methods from this dict.
RULES: dict[str, Callable[[int], AskingPolicy]] = {
    "hardcoded": lambda seed: HardCodedMediator(),
    "always": lambda seed: AlwaysMediator(),
    "random": lambda seed: RandomMediator(RANDOM_ASK_PROB, seed),
    "onchange": lambda seed: OnChangeMediator(),
}
