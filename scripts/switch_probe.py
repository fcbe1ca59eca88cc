"""Is the information there? (the learner issue, item 1): on the test episodes where OnChange
and Hard-coded end differently, the asking policy's own inputs at OnChange's first switch
(the running option, its step, the latest sensors, the facts) against whether the switch won
the episode; a leave-one-out logistic regression and the best single-feature threshold
against the majority guess.

    python scripts/switch_probe.py --out docs/records/learner/switch_probe.json
"""

from __future__ import annotations

import argparse
import gzip
import json
from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.engine import EngineConfig
from when2ask_manip.mediator.baselines import OnChangeMediator
from when2ask_manip.mediator.env import MediatorConfig
from when2ask_manip.mediator.evaluate import episode_schedule
from when2ask_manip.mediator.vec_env import VecMediatorEnv
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.skills.names import skill_rule_definitions, skill_rule_gates
from when2ask_manip.task import SENSOR_DIM, SENSOR_NAMES

RECORDS = Path(__file__).resolve().parents[1] / "docs" / "records" / "headroom"
SENSORS = ("apple_dist", "apple_bearing", "goal_dist", "goal_bearing", "is_holding",
           "ee_rest_dx", "ee_rest_dy", "ee_rest_dz")


class FirstSwitch(OnChangeMediator):
    """OnChange that keeps, per episode, its inputs at the ask whose answer first left the
    running option (read at the next step: the option it then runs)."""

    def __init__(self) -> None:
        super().__init__()
        self.first: dict[int, dict] = {}
        self._pending: dict[int, dict] = {}
        self._seed: dict[int, int] = {}

    def reset(self, seed: int | None = None, slot: int = 0) -> None:
        super().reset(seed, slot)
        self._seed[slot] = seed
        self._pending.pop(slot, None)

    def act(self, obs: dict[str, np.ndarray], info: dict, slot: int = 0) -> int:
        seed = self._seed[slot]
        pending = self._pending.pop(slot, None)
        if pending is not None and info.get("option") != pending["option"] \
                and seed not in self.first:
            self.first[seed] = {**pending, "to": info.get("option")}
        action = super().act(obs, info, slot)
        if action and info.get("option") is not None and not info.get("option_done"):
            latest = obs["sensors"][-SENSOR_DIM:]
            self._pending[slot] = {
                "option": info["option"], "option_steps": int(info["option_steps"]),
                "facts": sorted(info["facts"]),
                **{n: float(latest[SENSOR_NAMES.index(n)]) for n in SENSORS}}
        return action


def _load(name: str) -> list[dict]:
    return json.loads(gzip.decompress((RECORDS / name).read_bytes()))["episodes"]


def _features(row: dict, facts: list[str], options: list[str]) -> np.ndarray:
    return np.array([row["option_steps"], *(row[n] for n in SENSORS),
                     abs(row["apple_bearing"]), *(f in row["facts"] for f in facts),
                     *(row["option"] == o for o in options)], np.float64)


def logistic_loo(x: np.ndarray, y: np.ndarray, l2: float = 1.0, steps: int = 2000) -> float:
    """Leave-one-out accuracy of an L2-regularised logistic regression (standardised
    features, gradient descent)."""
    hits = 0
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        mu, sd = x[keep].mean(0), x[keep].std(0) + 1e-9
        xt, w, b = (x[keep] - mu) / sd, np.zeros(x.shape[1]), 0.0
        for _ in range(steps):
            p = 1 / (1 + np.exp(-(xt @ w + b)))
            w -= 0.1 * (xt.T @ (p - y[keep]) / len(xt) + l2 * w / len(xt))
            b -= 0.1 * float(np.mean(p - y[keep]))
        hits += int((((x[i] - mu) / sd) @ w + b > 0) == bool(y[i]))
    return hits / len(y)


def threshold_loo(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """Leave-one-out accuracy of the best single-feature threshold chosen on the rest, and
    the feature chosen most often."""
    hits, chosen = 0, []
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        best = (-1.0, 0, 0.0, 1)
        for j in range(x.shape[1]):
            for t in np.unique(x[keep, j]):
                for sign in (1, -1):
                    acc = float(np.mean((sign * (x[keep, j] - t) > 0) == y[keep]))
                    if acc > best[0]:
                        best = (acc, j, t, sign)
        _, j, t, sign = best
        chosen.append(j)
        hits += int((sign * (x[i, j] - t) > 0) == bool(y[i]))
    return hits / len(y), int(np.bincount(chosen).argmax())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--num-envs", type=int, default=16)
    p.add_argument("--limit", type=int, default=0, help="the first N such episodes (0: all)")
    a = p.parse_args()
    hard, onchange = _load("habitat_hardcoded.json.gz"), _load("habitat_onchange.json.gz")
    won = {h["seed"] for h, o in zip(hard, onchange, strict=True) if o["stage3"] > h["stage3"]}
    lost = {h["seed"] for h, o in zip(hard, onchange, strict=True) if o["stage3"] < h["stage3"]}
    schedule = [r for r in episode_schedule(250, 0, "test") if r[0] in won | lost]
    schedule = schedule[:a.limit or None]
    planner = Planner(PlannerConfig())
    nav_gate, pick_gate = skill_rule_gates("habitat")
    env = VecMediatorEnv(planner.plan, MediatorConfig(
        split="test", skill_definitions=skill_rule_definitions("habitat")), actor="learned",
        engine=EngineConfig(num_envs=a.num_envs), plan_many=planner.plan_many,
        nav_stop_gate=nav_gate, pick_grip_gate=pick_gate)
    policy = FirstSwitch()
    try:
        records = env.run_episodes(policy, schedule)
    finally:
        env.close()
    recorded = {o["seed"]: o for o in onchange}
    same = sum(r["stage3"] == recorded[r["seed"]]["stage3"] for r in records)
    rows = [{"seed": s, "won": s in won, **policy.first[s]} for s, _ in schedule
            if s in policy.first]
    facts = sorted({f for r in rows for f in r["facts"]})
    options = sorted({r["option"] for r in rows})
    x = np.stack([_features(r, facts, options) for r in rows])
    y = np.array([r["won"] for r in rows], np.float64)
    names = ["option_steps", *SENSORS, "abs_apple_bearing", *facts, *options]
    logistic = logistic_loo(x, y)
    single, feature = threshold_loo(x, y)
    majority = max(y.mean(), 1 - y.mean())
    out = {"episodes": len(schedule), "won": len(won), "lost": len(lost),
           "replayed_as_recorded": same, "rows": len(rows), "features": names,
           "majority": majority, "logistic_loo": logistic, "threshold_loo": single,
           "threshold_feature": names[feature],
           "by_option": {o: {"won": sum(r["won"] for r in rows if r["option"] == o),
                             "lost": sum(not r["won"] for r in rows if r["option"] == o)}
                         for o in options},
           "examples": rows}
    write_json_atomic(a.out, out)
    print(json.dumps({k: v for k, v in out.items() if k != "examples"}, indent=1))


if __name__ == "__main__":
    main()
