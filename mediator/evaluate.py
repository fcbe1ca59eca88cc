"""Seeded evaluation of an asking policy on held-out episodes: per-episode records and summary."""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from mediator.baselines import AskingPolicy
from mediator.env import MediatorEnv
from skills.chain import episode_end, wilson_interval


def run_episode(env: MediatorEnv, policy: AskingPolicy, seed: int,
                spec_index: int | None = None) -> dict:
    """One episode; returns its stage flags, interactions, steps, LLM wall time and end."""
    options = None if spec_index is None else {"spec_index": spec_index}
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(seed)
    llm_wall, start = 0.0, time.perf_counter()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        if info["plan"] is not None:
            llm_wall += info["plan"]["latency_s"]
    return {"seed": seed, "spec_index": env.env.episode_spec.index,
            "stage1": bool(info.get("stage1")), "stage2": bool(info.get("stage2")),
            "stage3": bool(info.get("stage3")), "interactions": env.interactions,
            "steps": env.steps, "llm_wall_s": llm_wall, "wall_s": time.perf_counter() - start,
            "end": episode_end(info, terminated)}


def summarize_episodes(records: list[dict]) -> dict:
    n = len(records)
    out = {}
    for k in ("stage1", "stage2", "stage3"):
        hits = sum(r[k] for r in records)
        out[f"{k}_success"] = {"mean": hits / n if n else 0.0, "ci95": wilson_interval(hits, n)}
    for k in ("interactions", "steps", "llm_wall_s"):
        out[k] = {"mean": float(np.mean([r[k] for r in records])) if n else 0.0}
    return out


def evaluate(env: MediatorEnv, policy: AskingPolicy, episodes: int, seed: int = 0) -> dict:
    """Episode k uses reset seed seed + k on spec k (mod the split's size)."""
    n_specs = len(env.env.specs)
    records = [run_episode(env, policy, seed + k, (seed + k) % n_specs)
               for k in tqdm(range(episodes), desc=f"evaluate {policy.name}", unit="ep")]
    return {"method": policy.name, "split": env.config.split, "seed": seed,
            "episodes": records, "summary": summarize_episodes(records)}
