"""The rollout engine's envs as lanes: start any episode in any env, step a subset, move a
whole episode state from one env to another (the oracle's lookahead)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any


class EngineLanes:
    """Mixed into the rollout engine (its _tracks, _call, actor and schedule): the calls that
    drive its envs one by one instead of as SB3's VecEnv."""

    def start_episodes(self, resets: dict[int, tuple[int, dict | None]]) -> dict[int, dict]:
        """Starts the given episode in each named env, outside any schedule: {env: info}.
        With an empty schedule (`self.clear_schedule()`) an ended env then waits idle."""
        out = self._call("reset", {k: (r,) for k, r in resets.items()})
        for k, (_, info, facts, actor_obs) in out.items():
            self._begin(k, (-1, resets[k]), info, facts)
            self._tracks[k].obs = actor_obs
            self._tracks[k].active = True
        return {k: self._tracks[k].info for k in resets}

    def clear_schedule(self) -> None:
        """No further episodes: an env whose episode ends stays idle until told otherwise."""
        self._episodes = iter(())

    def step_envs(self, actions: dict[int, int]) -> dict[int, tuple]:
        """One mediator step of the named envs only: {env: (obs, reward, done, info)}."""
        return self._step_slots(actions)

    def track(self, k: int) -> tuple[Any, dict, list[str]]:
        """Env k's running option, last info and facts (the main process's copy)."""
        t = self._tracks[k]
        return t.option, t.info, t.facts

    def snapshot(self, slots: Sequence[int]) -> dict[int, dict]:
        """The whole state of each named env's episode (the worker's MediatorCore, this
        process's bookkeeping and learned-skill states): restore() puts it into any env."""
        cores = self._call("snapshot", {k: () for k in slots})
        out = {}
        for k in slots:
            t = self._tracks[k]
            out[k] = {"core": cores[k], "option": t.option, "info": dict(t.info),
                      "facts": list(t.facts), "reset": t.reset, "llm_wall": t.llm_wall,
                      "actor": None if self.actor is None else self.actor.get_slot(k)}
        return out

    def restore(self, states: dict[int, dict]) -> None:
        """Puts snapshot() states into the named envs (each into any env)."""
        out = self._call("restore", {k: (s["core"],) for k, s in states.items()})
        for k, s in states.items():
            t = self._tracks[k]
            t.option, t.info, t.facts = s["option"], dict(s["info"]), list(s["facts"])
            t.reset, t.llm_wall, t.pending, t.active = s["reset"], s["llm_wall"], None, True
            t.obs = out[k][1]
            t.start = time.perf_counter()
            if self.actor is not None:
                self.actor.set_slot(k, s["actor"])

