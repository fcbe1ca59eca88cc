"""Seeded evaluation of an asking policy on any task's held-out episodes: per-episode records and
summary, in this process or on the rollout engine."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from when2ask_manip.engine import Reset, episode_schedule
from when2ask_manip.mediator.baselines import AskingPolicy
from when2ask_manip.mediator.env import MediatorEnv
from when2ask_manip.mediator.rollout_engine import RolloutEngine
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.vec_env import VecMediatorEnv
from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.planner.vocabulary import correct_option
from when2ask_manip.skills.chain import wilson_interval

MEASURES = ("stage1", "stage2", "stage3")  # Pick&Place's; a task's (MiniGrid) is "success"


def test_schedule(env: Any, episodes: int, seed: int) -> list[Reset]:
    """Episode k of an evaluation on `env`: Pick&Place's episode_schedule, or a task's (the
    MiniGrid rooms') test seed k mod their number; either way its policy is seeded seed + k."""
    task = getattr(env, "task", None)
    if task is None:
        return episode_schedule(episodes, seed, env.config.split)
    _check_episodes(episodes)
    return [(task.test_seeds[k % len(task.test_seeds)], None) for k in range(episodes)]


def _check_episodes(episodes: int) -> None:
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is not allowed; it must be a positive int")


def run_episode(env: MediatorEnv | TaskMediatorEnv, policy: AskingPolicy, seed: int,
                spec_index: int | None = None, policy_seed: int | None = None) -> dict:
    """One episode in this process (reset seed `seed`, Pick&Place's spec `spec_index`; the
    policy seeded with policy_seed, default `seed`); returns the env's record with the LLM's
    and the episode's wall times (Pick&Place's is the rollout engine's record)."""
    options = None if spec_index is None else {"spec_index": spec_index}
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(seed if policy_seed is None else policy_seed)
    llm_wall, start = 0.0, time.perf_counter()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        if env.last_plan_cost is not None:
            llm_wall += env.last_plan_cost.get("latency_s", 0.0)
    return {**env.record(info, terminated), "llm_wall_s": llm_wall,
            "wall_s": time.perf_counter() - start}


def summarize_episodes(records: list[dict], measures: tuple[str, ...] = MEASURES) -> dict:
    """Each measure's rate with its 95 % Wilson interval ("<measure>_success"; a task's
    "success" as it is), and the mean interactions, steps and LLM wall time."""
    n = len(records)
    out = {}
    for k in measures:
        hits = sum(r[k] for r in records)
        key = k if k == "success" else f"{k}_success"
        out[key] = {"mean": hits / n if n else 0.0, "ci95": wilson_interval(hits, n)}
    for k in ("interactions", "steps", "llm_wall_s"):
        out[k] = {"mean": float(np.mean([r[k] for r in records])) if n else 0.0}
    return out


def evaluate(env: MediatorEnv | TaskMediatorEnv | RolloutEngine, policy: AskingPolicy,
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
        records = []
        for k, (s, options) in enumerate(schedule):
            spec = None if options is None else options["spec_index"]
            records.append(run_episode(env, policy, s, spec, policy_seed=seed + k))
            finished(records[-1])
        engine = {"num_envs": 1, "workers": 0}
    bar.close()
    for r in records:
        r.pop("index", None)
    task = getattr(env, "task", None)
    report = {"method": policy.name, "split": "test" if task else env.config.split,
              "seed": seed, "engine": engine, "episodes": records,
              "summary": summarize_episodes(records, ("success",) if task else MEASURES)}
    if task is not None:
        report = {"task": task.name, **report, "penalty": env.config.penalty}
    if getattr(policy, "path", None) is not None:  # a learned policy: which file it was
        report["checkpoint"] = str(policy.path)
    return report


@dataclass
class RulePlan:
    """A planner answer from a rule, no LLM (the fixed task order, the ground truth)."""

    option: Option

    def to_dict(self) -> dict:
        return {"option": self.option.value, "latency_s": 0.0, "cache_hit": False}


def rule_planner(facts: list[str], current: Option | None) -> RulePlan:
    """The ground-truth rule in place of the LLM (benchmarks and tests of the engine: the
    LLM's cost is the planner benchmark's; its cache makes repeated facts free anyway)."""
    return RulePlan(correct_option(facts))


def fixed_order_plan(facts: list[str], current: Option | None) -> RulePlan:
    """The option after `current` in TASK_ORDER (the first before any; the last stays): with
    the Hard-coded asking policy this is the fixed-order chain, run by the rollout engine."""
    if current is None:
        return RulePlan(TASK_ORDER[0])
    k = TASK_ORDER.index(current)
    return RulePlan(TASK_ORDER[min(k + 1, len(TASK_ORDER) - 1)])


def evaluate_chain(env: VecMediatorEnv, episodes: int, seed: int = 0) -> dict:
    """The actor's skills in the fixed option order on `env` (built with fixed_order_plan):
    stage rates with 95 % intervals, mean env steps, and why episodes ended."""
    from when2ask_manip.mediator.baselines import HardCodedMediator

    report = evaluate(env, HardCodedMediator(), episodes, seed)
    records = report["episodes"]
    out: dict = {"episodes": len(records)}
    for k in ("stage1", "stage2", "stage3"):
        hits = sum(r[k] for r in records)
        out[k] = hits / len(records)
        out[f"{k}_ci95"] = wilson_interval(hits, len(records))
    out["mean_steps"] = float(np.mean([r["env_steps"] for r in records]))
    ends: dict[str, int] = {}
    for r in records:
        ends[r["end"]] = ends.get(r["end"], 0) + 1
    out["ends"] = ends
    out["engine"] = report["engine"]
    out["per_episode"] = records
    return out
