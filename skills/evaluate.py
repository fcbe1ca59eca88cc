"""Evaluates one skill (learned or scripted) on seeded held-out episodes of its skill env,
many episodes at once: the envs in worker processes, the policy batched here."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from when2ask_manip.engine import SKILL_FORWARDS, Reset, episode_schedule, run_schedule
from when2ask_manip.options import Option
from when2ask_manip.skills.checkpoint import check_render_size, load_skill_policy, skill_depth_size
from when2ask_manip.skills.learned import ComposedStepper, SkillStepper, make_stepper
from when2ask_manip.skills.names import NAV_STOP_GATE, PICK_GRIP_GATE
from when2ask_manip.skills.skill_env import SkillEnv, SkillEnvConfig, skill_action_index
from when2ask_manip.stats import wilson_interval
from when2ask_manip.worker_pool import SlotFactory, WorkerError, WorkerPool


class SkillSlot:
    """A SkillEnv in a worker; `step(None)` lets the scripted expert act there."""

    def __init__(self, config: SkillEnvConfig) -> None:
        self.env = SkillEnv(config)

    def reset(self, seed: int, options: dict | None = None) -> tuple:
        return self.env.reset(seed=seed, options=options)

    def step(self, action: np.ndarray | None) -> tuple:
        if action is None:
            action = self.env.expert_action()
        return self.env.step(action)

    def close(self) -> None:
        self.env.close()


def evaluate_skill(skill: str, actor: str | Path, episodes: int, seed: int = 0,
                   split: str = "test", depth_size: int | None = None, threads: int = 0,
                   nav_handoff_prob: float = 0.0, num_envs: int = 8, workers: int = 2,
                   progress: Callable[[dict], None] | None = None,
                   nav_stop_gate: str = NAV_STOP_GATE,
                   pick_grip_gate: str = PICK_GRIP_GATE,
                   definitions: str = "benchmark", skill_forward: str = "torch") -> dict:
    """Success rate (95 % Wilson interval) over `episodes` seeded episodes (episode k: reset
    seed seed + k on spec (seed + k) mod the split's size, engine.episode_schedule, the same
    whatever num_envs is).

    actor: a checkpoint path (deterministic actions), "scripted" (the expert) or "random"
    (uniform actions in [-1, 1], seeded per episode: the floor any learned skill must beat).
    depth_size: rendered depth side (default: what the checkpoint was trained on; 128 for the
    scripted and random actors). threads: torch threads here (0: torch's default).
    nav_handoff_prob: Navigate's share of episodes that start where the chain hands over.
    num_envs / workers: episodes run together / the worker processes that hold them.
    progress(record): runs as each episode finishes (a progress bar, a JsonLines log).
    nav_stop_gate: a learned Navigate's stop gate (SkillStepper; the default is the chain's and
    the mediator's, "none" scores the network's own stop output alone). pick_grip_gate: a
    learned Pick's grip gate (SkillStepper; "none" scores the network's own grip output).
    definitions: whose skill definitions the episodes follow (SKILL_DEFINITIONS: "habitat"
    scores Navigate by NavToObjSuccess and starts Pick and Place up to 2 m away).
    skill_forward: what runs a learned policy's ResNet (EngineConfig.skill_forward)."""
    for name, value, low in (("episodes", episodes, 1), ("seed", seed, 0),
                             ("threads", threads, 0), ("num_envs", num_envs, 1),
                             ("workers", workers, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ValueError(f"{name}={value!r} is not allowed; it must be an int >= {low}")
    if skill_forward not in SKILL_FORWARDS:
        raise ValueError(f"skill_forward={skill_forward!r} is not allowed; use one of "
                         f"{SKILL_FORWARDS}")
    if threads:
        torch.set_num_threads(threads)
    stepper, render = None, 128 if depth_size is None else depth_size
    if actor not in ("scripted", "random"):
        policy, payload = load_skill_policy(Path(actor))
        if payload["skill"] != skill:
            raise ValueError(f"{actor} holds the {payload['skill']!r} skill, not {skill!r}")
        render = skill_depth_size(payload) if depth_size is None else depth_size
        check_render_size(render, payload, actor)
        wanted = len(skill_action_index(skill, definitions=definitions))
        if policy.action_dim != wanted:
            raise ValueError(f"{actor} drives {policy.action_dim} action dims; the {skill} "
                             f"skill under definitions={definitions!r} takes {wanted}")
        if skill_forward == "onnxruntime":
            from when2ask_manip.skills.onnx_forward import onnxruntime_policy

            policy = onnxruntime_policy(policy)
        stepper = make_stepper(policy, skill, min(num_envs, episodes),
                               nav_stop_gate=nav_stop_gate, pick_grip_gate=pick_grip_gate)
    config = SkillEnvConfig(skill=skill, split=split, depth_size=render,
                            nav_handoff_prob=nav_handoff_prob, definitions=definitions)
    n = min(num_envs, episodes)
    pool = WorkerPool(SlotFactory(SkillSlot, (config,)), n, workers)
    t0 = time.perf_counter()
    try:
        lanes = _SkillLanes(pool, stepper, actor, len(SkillEnv.action_index_of(config)))
        records = run_schedule(lanes, n, episode_schedule(episodes, seed, split), progress)
    except WorkerError as err:
        raise WorkerError(err.slot, f"{skill} evaluation, env {err.slot}: {err}") from err
    finally:
        pool.close()
    wall = time.perf_counter() - t0
    steps_total = sum(r["steps"] for r in records)
    hits = sum(r["success"] for r in records)
    return {"skill": skill, "actor": str(actor), "definitions": definitions,
            "nav_handoff_prob": nav_handoff_prob,
            "nav_stop_gate": stepper.nav_stop_gate if stepper is not None else "none",
            "pick_grip_gate": stepper.pick_grip_gate if stepper is not None else "none",
            "split": split, "seed": seed, "n": episodes, "depth_size": render,
            # episode k on spec (seed + k) mod n (engine.episode_schedule); reports without the
            # field drew each spec from the env's generator (replays: failure_replay)
            "schedule": "episode_schedule",
            "engine": {"num_envs": n, "workers": pool.n_workers,
                       "torch_threads": torch.get_num_threads(),
                       **({"skill_forward": skill_forward} if skill_forward != "torch" else {})},
            "success_rate": hits / episodes, "ci95": list(wilson_interval(hits, episodes)),
            "mean_steps": float(np.mean([r["steps"] for r in records])),
            "ms_per_step": 1000 * wall / max(1, steps_total), "episodes": records}


class _SkillLanes:
    """The pool's skill envs as engine.run_schedule's lanes: the batched learned skill, the
    scripted expert (acting in the worker) or the random actor (its draws seeded by each
    episode's reset seed) acts; a record per finished episode."""

    def __init__(self, pool: WorkerPool, stepper: SkillStepper | ComposedStepper | None,
                 actor, a_dim: int) -> None:
        self.pool, self.stepper, self.actor, self.a_dim = pool, stepper, actor, a_dim
        self.obs: dict[int, dict] = {}
        self.episode: dict[int, dict] = {}  # lane -> the running episode's bookkeeping

    def start(self, episodes: dict[int, tuple[int, Reset]]) -> None:
        for lane, (_, (seed, _options)) in episodes.items():
            self.episode[lane] = {"seed": seed, "ret": 0.0, "steps": 0,
                                  "rng": np.random.default_rng(seed)}
        out = self.pool.call("reset", {lane: reset for lane, (_, reset) in episodes.items()})
        for lane, (o, info) in out.items():
            self.obs[lane] = o
            self.episode[lane]["option"] = Option(info["option"])
        if self.stepper is not None:
            self.stepper.reset(list(episodes))

    def step(self, lanes: list[int]) -> dict[int, dict]:
        if self.stepper is not None:
            acts = self.stepper.act(lanes, np.stack([self.obs[k]["depth"] for k in lanes]),
                                    np.stack([self.obs[k]["sensors"] for k in lanes]),
                                    [self.episode[k]["option"] for k in lanes])
            actions = {k: (acts[i],) for i, k in enumerate(lanes)}
        elif self.actor == "random":
            actions = {k: (self.episode[k]["rng"].uniform(-1.0, 1.0, self.a_dim),)
                       for k in lanes}
        else:
            actions = {k: (None,) for k in lanes}
        ended = {}
        for k, (o, reward, term, trunc, info) in self.pool.call("step", actions).items():
            ep = self.episode[k]
            self.obs[k] = o
            ep["ret"] += reward
            ep["steps"] += 1
            if term or trunc:
                ended[k] = {"seed": ep["seed"], "spec_index": info["spec_index"],
                            "option": info["option"], "success": bool(info["success"]),
                            "timeout": bool(trunc), "steps": ep["steps"],
                            "return": round(ep["ret"], 3)}
        return ended
