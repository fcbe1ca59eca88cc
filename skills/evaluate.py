"""Evaluates one skill (learned or scripted) on seeded held-out episodes of its skill env."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from skills.chain import wilson_interval
from skills.checkpoint import LearnedSkill, load_skill_policy
from skills.skill_env import SkillEnv, SkillEnvConfig
from when2ask_manip.options import Option


def evaluate_skill(skill: str, actor: str | Path, episodes: int, seed: int = 0,
                   split: str = "test", depth_size: int = 128, threads: int = 0,
                   nav_handoff_prob: float = 0.0) -> dict:
    """Success rate (95 % Wilson interval) over `episodes` seeded episodes (seed + k).

    actor: a checkpoint path (deterministic actions), "scripted" (the expert) or "random"
    (uniform actions in [-1, 1], seeded: the floor any learned skill must beat). threads: torch
    threads (0: torch's default; 1 is faster when several evaluations share the cores).
    nav_handoff_prob: Navigate's share of episodes that start where the chain hands over."""
    if episodes <= 0:
        raise ValueError(f"episodes={episodes!r} is not allowed; it must be a positive int")
    if threads:
        torch.set_num_threads(threads)
    env = SkillEnv(SkillEnvConfig(skill=skill, split=split, depth_size=depth_size,
                                  nav_handoff_prob=nav_handoff_prob))
    policy, rng = None, np.random.default_rng(seed)
    if actor not in ("scripted", "random"):
        policy, payload = load_skill_policy(Path(actor))
        if payload["skill"] != skill:
            raise ValueError(f"{actor} holds the {payload['skill']!r} skill, not {skill!r}")
    records = []
    t0 = time.perf_counter()
    steps_total = 0
    try:
        for k in range(episodes):
            obs, info = env.reset(seed=seed + k)
            runner = None if policy is None else LearnedSkill(policy, skill,
                                                              Option(info["option"]))
            ret, steps = 0.0, 0
            while True:
                if runner is not None:
                    action = runner.act_skill(obs)
                elif actor == "random":
                    action = rng.uniform(-1.0, 1.0, env.action_space.shape)
                else:
                    action = env.expert_action()
                obs, reward, term, trunc, info = env.step(action)
                ret += reward
                steps += 1
                if term or trunc:
                    break
            steps_total += steps
            records.append({"seed": seed + k, "spec_index": info["spec_index"],
                            "option": info["option"], "success": bool(info["success"]),
                            "timeout": bool(trunc), "steps": steps, "return": round(ret, 3)})
    finally:
        env.close()
    wall = time.perf_counter() - t0
    hits = sum(r["success"] for r in records)
    return {"skill": skill, "actor": str(actor), "nav_handoff_prob": nav_handoff_prob,
            "split": split, "seed": seed, "n": episodes, "success_rate": hits / episodes,
            "ci95": list(wilson_interval(hits, episodes)),
            "mean_steps": float(np.mean([r["steps"] for r in records])),
            "ms_per_step": 1000 * wall / max(1, steps_total), "episodes": records}
