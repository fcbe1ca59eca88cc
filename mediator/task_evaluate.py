"""Seeded evaluation of an asking policy on a task's held-out test episodes (MiniGrid)."""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from when2ask_manip.mediator.baselines import AskingPolicy
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.skills.chain import wilson_interval


def evaluate_task(env: TaskMediatorEnv, policy: AskingPolicy, episodes: int = 100,
                  seed: int = 0, progress: bool = True) -> dict:
    """Episode k: the task's test seed k (mod their number); the policy's draws are seeded
    with seed + k. Returns the records and a summary in evaluate()'s schema (success
    {mean, ci95}, interactions, steps, llm_wall_s)."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is not allowed; it must be a positive int")
    seeds = env.task.test_seeds
    records = []
    for k in tqdm(range(episodes), desc=f"evaluate {policy.name}", unit="ep",
                  disable=not progress):
        obs, info = env.reset(seed=seeds[k % len(seeds)])
        policy.reset(seed + k)
        llm, start = 0.0, time.perf_counter()
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            if info["plan"] is not None:
                llm += info["plan"].get("latency_s", 0.0)
        records.append({**env.record(info, terminated), "llm_wall_s": llm,
                        "wall_s": time.perf_counter() - start})
    hits = sum(r["success"] for r in records)
    summary = {"success": {"mean": hits / episodes, "ci95": wilson_interval(hits, episodes)},
               **{k: {"mean": float(np.mean([r[k] for r in records]))}
                  for k in ("interactions", "steps", "llm_wall_s")}}
    report = {"task": env.task.name, "method": policy.name, "split": "test", "seed": seed,
              "penalty": env.config.penalty, "episodes": records, "summary": summary}
    if getattr(policy, "path", None) is not None:
        report["checkpoint"] = str(policy.path)
    return report
