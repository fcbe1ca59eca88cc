"""Is the information there? (the learner issue, item 1): the asking policy's own inputs at
a switch (the running option, its step, the latest sensors, the facts) against whether the
switch wins; a leave-one-out logistic regression and the best single-feature threshold
against the majority guess. Two sources:

- OnChange's first switch, on the test episodes where OnChange and Hard-coded end
  differently (reruns them): won = OnChange solved the episode;
- `--oracle REPORT`: every candidate of an `evaluate --method oracle` report (its
  `oracle_candidates`, no rerun): won = switching there reached a higher stage than keeping,
  on the candidates where the two differ; left out one episode at a time (an episode's
  candidates, 10 steps apart, are alike).

    python scripts/switch_probe.py --out docs/records/learner/switch_probe.json
    python scripts/switch_probe.py --oracle habitat_oracle.json.gz --out oracle_probe.json
"""

from __future__ import annotations

import argparse
import gzip
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.cli.args import add_engine_args, engine_config
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.engine import episode_schedule
from when2ask_manip.mediator.baselines import OnChangeMediator
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.vec_env import VecMediatorEnv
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


def _folds(n: int, groups: np.ndarray | None) -> list[np.ndarray]:
    """The held-out index sets: one row at a time, or one group (episode) at a time."""
    if groups is None:
        return [np.array([i]) for i in range(n)]
    return [np.flatnonzero(groups == g) for g in np.unique(groups)]


def logistic_loo(x: np.ndarray, y: np.ndarray, l2: float = 1.0, steps: int = 2000,
                 groups: np.ndarray | None = None) -> float:
    """Leave-one-out (or leave-one-group-out) accuracy of an L2-regularised logistic
    regression (standardised features, gradient descent)."""
    hits = 0
    for held in _folds(len(y), groups):
        keep = np.ones(len(y), bool)
        keep[held] = False
        mu, sd = x[keep].mean(0), x[keep].std(0) + 1e-9
        xt, w, b = (x[keep] - mu) / sd, np.zeros(x.shape[1]), 0.0
        for _ in range(steps):
            p = 1 / (1 + np.exp(-(xt @ w + b)))
            w -= 0.1 * (xt.T @ (p - y[keep]) / len(xt) + l2 * w / len(xt))
            b -= 0.1 * float(np.mean(p - y[keep]))
        hits += int(np.sum((((x[held] - mu) / sd) @ w + b > 0) == y[held].astype(bool)))
    return hits / len(y)


def threshold_loo(x: np.ndarray, y: np.ndarray,
                  groups: np.ndarray | None = None) -> tuple[float, int]:
    """Leave-one-out (or leave-one-group-out) accuracy of the best single-feature threshold
    chosen on the rest, and the feature chosen most often."""
    hits, chosen = 0, []
    for held in _folds(len(y), groups):
        keep = np.ones(len(y), bool)
        keep[held] = False
        best = (-1.0, 0, 0.0, 1)
        for j in range(x.shape[1]):
            for t in np.unique(x[keep, j]):
                for sign in (1, -1):
                    acc = float(np.mean((sign * (x[keep, j] - t) > 0) == y[keep]))
                    if acc > best[0]:
                        best = (acc, j, t, sign)
        _, j, t, sign = best
        chosen.append(j)
        hits += int(np.sum((sign * (x[held, j] - t) > 0) == y[held].astype(bool)))
    return hits / len(y), int(np.bincount(chosen).argmax())


def oracle_probe(report: dict) -> dict:
    """The probe on an oracle report's candidates (those whose switch and keep differ)."""
    rows, counts = [], {"candidates": 0, "win": 0, "loss": 0, "tie": 0, "no_sensors": 0}
    for e in report["episodes"]:
        for c in e.get("oracle_candidates", []):
            counts["candidates"] += 1
            d = c["switch_stage"] - c["keep_stage"]
            counts["win" if d > 0 else "loss" if d < 0 else "tie"] += 1
            if c.get("sensors") is None:
                counts["no_sensors"] += 1
            elif d != 0:
                rows.append({"seed": e["seed"], "won": d > 0, "option": c["option"],
                             "answer": c["answer"], "option_steps": c["option_steps"],
                             "facts": c["facts"], **{n: c["sensors"][n] for n in SENSORS}})
    if not counts["candidates"]:
        raise ValueError("the report has no oracle_candidates: run evaluate --method oracle "
                         "with this version")
    facts = sorted({f for r in rows for f in r["facts"]})
    options = sorted({r["option"] for r in rows})
    x = np.stack([_features(r, facts, options) for r in rows])
    y = np.array([r["won"] for r in rows], np.float64)
    groups = np.array([r["seed"] for r in rows])
    single, feature = threshold_loo(x, y, groups)
    names = ["option_steps", *SENSORS, "abs_apple_bearing", *facts, *options]
    by: dict[str, dict[str, int]] = {}
    for r in rows:
        key = f"{r['option']} -> {r['answer']}"
        by.setdefault(key, {"win": 0, "loss": 0})["win" if r["won"] else "loss"] += 1
    per_switch = {}  # the same probe within each kind of switch with enough rows
    for key in by:
        sel = np.array([f"{r['option']} -> {r['answer']}" == key for r in rows])
        if sel.sum() >= 20 and 0 < y[sel].mean() < 1:
            acc, j = threshold_loo(x[sel], y[sel], groups[sel])
            per_switch[key] = {"rows": int(sel.sum()),
                               "majority": float(max(y[sel].mean(), 1 - y[sel].mean())),
                               "logistic_leave_one_episode_out": logistic_loo(
                                   x[sel], y[sel], groups=groups[sel]),
                               "threshold_leave_one_episode_out": acc,
                               "threshold_feature": names[j]}
    return {**counts, "rows": len(rows), "episodes_with_rows": len(set(groups.tolist())),
            "features": names, "majority": max(y.mean(), 1 - y.mean()),
            "logistic_leave_one_episode_out": logistic_loo(x, y, groups=groups),
            "threshold_leave_one_episode_out": single, "threshold_feature": names[feature],
            "by_switch": by, "per_switch": per_switch,
            "medians_win_loss": {n: [float(np.median([r[n] for r in rows if r["won"] == w]))
                                     for w in (True, False)]
                                 for n in ("apple_dist", "apple_bearing", "option_steps")},
            "examples": rows}


@dataclass(frozen=True)
class SwitchProbeArgs:
    """The probe's settings (its flags besides the engine's)."""

    out: Path | None = None  # the probe's JSON
    limit: int = setting(0, low=0)  # the first N such episodes (0: all)
    # an evaluate --method oracle report (.json or .json.gz): probe its candidates instead
    oracle: Path | None = None


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_config_args(p, SwitchProbeArgs, check_bounds=True, types={"out": Path, "oracle": Path},
                    required=("out",))
    add_engine_args(p, num_envs=16)  # the engine's flags, checked as they parse
    a = p.parse_args()
    if a.oracle is not None:
        from when2ask_manip.mediator.results_table import load_report

        try:
            out = oracle_probe(load_report(a.oracle))
        except (ValueError, FileNotFoundError) as err:
            p.error(str(err))
        write_json_atomic(a.out, out)
        print(json.dumps({k: v for k, v in out.items() if k != "examples"}, indent=1))
        return
    hard, onchange = _load("habitat_hardcoded.json.gz"), _load("habitat_onchange.json.gz")
    won = {h["seed"] for h, o in zip(hard, onchange, strict=True) if o["stage3"] > h["stage3"]}
    lost = {h["seed"] for h, o in zip(hard, onchange, strict=True) if o["stage3"] < h["stage3"]}
    schedule = [r for r in episode_schedule(250, 0, "test") if r[0] in won | lost]
    schedule = schedule[:a.limit or None]
    planner = Planner(PlannerConfig())
    nav_gate, pick_gate = skill_rule_gates("habitat")
    env = VecMediatorEnv(planner.plan, MediatorConfig(
        split="test", skill_definitions=skill_rule_definitions("habitat")), actor="learned",
        engine=engine_config(a), plan_many=planner.plan_many,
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
