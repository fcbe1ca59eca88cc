"""Why an asking policy learns or does not: per PPO rollout, the value fit and the advantages
of its asks, where the facts had changed since its last ask and where they had not."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from when2ask_manip.mediator.protocol import ASK, TaskMediatorConfig, forced_decision


def explained_variance(values: np.ndarray, returns: np.ndarray) -> float:
    """1 - Var(returns - values) / Var(returns): 1 a perfect critic, 0 one no better than
    the mean, NaN where the returns do not vary."""
    var = float(np.var(returns))
    return float("nan") if var == 0 else 1.0 - float(np.var(returns - values)) / var


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if x.size else None


class AskDiagnostics:
    """Fed every vector step's infos and dones (in the order PPO collects them), then the
    rollout buffer at the rollout's end. A decision is *forced* where the mediator asks
    whatever the policy says (no option runs; with ask_on_termination, the running option's
    test passed on the last step) or keeps whatever it says (keep_unless_changed, the facts
    unchanged): PPO still credits the action it sampled there, so those steps carry no
    signal. A decision's facts have *changed* where they differ from the facts at that env's
    last ask (what OnChange asks on)."""

    def __init__(self, n_envs: int, ask_on_termination: bool,
                 keep_unless_changed: bool = False, decide_every: int = 0) -> None:
        # the protocol's own rule decides what is forced (protocol.forced_decision)
        self.rule = TaskMediatorConfig(ask_on_termination=ask_on_termination,
                                       keep_unless_changed=keep_unless_changed,
                                       decide_every=decide_every)
        self._forced = np.ones(n_envs, dtype=bool)  # the next decision is forced
        self._facts: list[list[str] | None] = [None] * n_envs  # what the next decision sees
        self._asked: list[list[str] | None] = [None] * n_envs  # the facts at the last ask
        self._rows: list[tuple[np.ndarray, np.ndarray]] = []  # per step: forced, changed (E,)

    def on_step(self, infos: Sequence[dict], dones: Sequence[bool]) -> None:
        """After a vector step: record the decision just taken, then what the next one sees."""
        changed = np.array([f is not None and a is not None and f != a
                            for f, a in zip(self._facts, self._asked, strict=True)])
        self._rows.append((self._forced.copy(), changed))
        for e, (info, done) in enumerate(zip(infos, dones, strict=True)):
            facts = list(info.get("facts") or [])
            if info.get("asked"):
                # (the first decision's facts come with the reset, which a VecEnv does not
                # return: the facts after that step stand in for them)
                self._asked[e] = self._facts[e] if self._facts[e] is not None else facts
            if done:
                self._forced[e], self._facts[e], self._asked[e] = True, None, None
            else:
                self._forced[e] = forced_decision(self.rule, info)
                self._facts[e] = facts

    def summary(self, actions: np.ndarray, advantages: np.ndarray, values: np.ndarray,
                returns: np.ndarray) -> dict:
        """The rollout's figures; actions, advantages, values, returns (T, E) as PPO's rollout
        buffer holds them after computing the advantages. Clears the recorded steps."""
        rows, self._rows = self._rows[-len(advantages):], []
        if len(rows) != len(advantages):
            return {"explained_variance": explained_variance(values, returns)}
        forced = np.stack([f for f, _ in rows])  # (T, E)
        changed = np.stack([c for _, c in rows])
        asks = actions.reshape(advantages.shape) == ASK
        free = ~forced
        out = {"explained_variance": explained_variance(values, returns),
               "advantage_std": float(np.std(advantages)),
               "forced_share": float(forced.mean()),
               "ask_rate_free": _mean(asks[free].astype(float)),
               "changed_share_free": _mean(changed[free].astype(float))}
        for where, mask in (("changed", free & changed), ("unchanged", free & ~changed)):
            for act, sel in (("ask", asks), ("keep", ~asks)):
                adv = advantages[mask & sel]
                out[f"{act}_{where}_n"] = int(adv.size)
                out[f"{act}_{where}_adv"] = _mean(adv)
                out[f"{act}_{where}_positive"] = _mean((adv > 0).astype(float))
        return out


__all__ = ["AskDiagnostics", "explained_variance"]
