"""Seeded evaluation of an asking policy on any task's held-out episodes: per-episode records and
summary, in this process or on the rollout engine."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from when2ask_manip.engine import Reset, run_schedule
from when2ask_manip.mediator.baselines import AskingPolicy
from when2ask_manip.mediator.rollout_engine import RolloutEngine
from when2ask_manip.stats import wilson_interval

MEASURES = ("stage1", "stage2", "stage3")  # Pick&Place's; a task's (MiniGrid) is "success"


def test_schedule(env: Any, episodes: int, seed: int) -> list[Reset]:
    """Episode k of an evaluation on a mediator env (either kind): its task's test schedule
    (MediatorTask.test_schedule); its policy is seeded seed + k."""
    return env.task.test_schedule(episodes, seed, env.config)


class _EnvLanes:
    """One mediator env in this process as engine.run_schedule's lane: the policy acts, the
    env steps; its record with the LLM's and the episode's wall times at the end (each
    episode's policy seeded policy_seeds[k], default its reset seed)."""

    def __init__(self, env: gym.Env, policy: AskingPolicy,
                 policy_seeds: Sequence[int] | None = None) -> None:
        self.env, self.policy, self.policy_seeds = env, policy, policy_seeds

    def start(self, episodes: dict[int, tuple[int, Reset]]) -> None:
        ((k, (seed, options)),) = episodes.values()  # one lane
        self.obs, self.info = self.env.reset(seed=seed, options=options)
        self.policy.reset(seed if self.policy_seeds is None else self.policy_seeds[k])
        self.llm_wall, self.t0 = 0.0, time.perf_counter()

    def step(self, lanes: list[int]) -> dict[int, dict]:
        self.obs, _, terminated, truncated, self.info = self.env.step(
            self.policy.act(self.obs, self.info))
        if self.env.last_plan_cost is not None:
            self.llm_wall += self.env.last_plan_cost.get("latency_s", 0.0)
        if not (terminated or truncated):
            return {}
        return {0: {**self.env.record(self.info, terminated), "llm_wall_s": self.llm_wall,
                    "wall_s": time.perf_counter() - self.t0}}


def run_episode(env: gym.Env, policy: AskingPolicy, seed: int,
                spec_index: int | None = None, policy_seed: int | None = None) -> dict:
    """One episode of a mediator env in this process (reset seed `seed`, Pick&Place's spec
    `spec_index`; the policy seeded with policy_seed, default `seed`); returns the env's
    record with the LLM's and the episode's wall times."""
    options = None if spec_index is None else {"spec_index": spec_index}
    seeds = None if policy_seed is None else [policy_seed]
    return run_schedule(_EnvLanes(env, policy, seeds), 1, [(seed, options)])[0]


def summarize_episodes(records: list[dict], measures: tuple[str, ...] = MEASURES) -> dict:
    """Each measure's rate with its 95 % Wilson interval ("<measure>_success"; a task's
    "success" as it is), and the mean interactions, steps and LLM wall time; where the records
    split their asks by kind (protocol.ASK_KINDS), each kind's mean ("asks")."""
    n = len(records)
    out = {}
    for k in measures:
        hits = sum(r[k] for r in records)
        key = k if k == "success" else f"{k}_success"
        out[key] = {"mean": hits / n if n else 0.0, "ci95": wilson_interval(hits, n)}
    for k in ("interactions", "steps", "llm_wall_s"):
        out[k] = {"mean": float(np.mean([r[k] for r in records])) if n else 0.0}
    if n and all("asks" in r for r in records):
        out["asks"] = {k: float(np.mean([r["asks"][k] for r in records]))
                       for k in records[0]["asks"]}
    return out


def evaluate(env: gym.Env | RolloutEngine, policy: AskingPolicy,
             episodes: int, seed: int = 0, on_episode: Callable[[dict], None] | None = None,
             progress: bool = True) -> dict:
    """Every task's evaluation: episode k is test_schedule's k, whatever the number of envs,
    its policy seeded seed + k; records come back in episode order. `on_episode(record)`
    runs as each episode finishes (in finishing order), e.g. a JsonLines log."""
    schedule = test_schedule(env, episodes, seed)
    bar = tqdm(total=episodes, desc=f"evaluate {policy.name}", unit="ep", disable=not progress)

    def finished(record: dict) -> None:
        bar.update()
        if on_episode is not None:
            on_episode(record)

    if isinstance(env, RolloutEngine):
        records = env.run_episodes(policy, schedule, progress=finished,
                                   policy_seeds=[seed + k for k in range(episodes)])
        engine = env.engine.to_dict()
    else:
        lanes = _EnvLanes(env, policy, [seed + k for k in range(episodes)])
        records = run_schedule(lanes, 1, schedule, finished)
        engine = {"num_envs": 1, "workers": 0}
    bar.close()
    for r in records:
        r.pop("index", None)
    task = env.task
    report = {**task.report_fields(env.config), "method": policy.name,
              "split": task.split(env.config), "seed": seed, "engine": engine,
              "episodes": records, "summary": summarize_episodes(records, task.measures)}
    if getattr(policy, "path", None) is not None:  # a learned policy: which file it was
        report["checkpoint"] = str(policy.path)
    return report
