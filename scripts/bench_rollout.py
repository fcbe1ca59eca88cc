"""Benchmarks the rollout engine: learned-actor mediator steps/s for today's path
(MediatorEnv in SubprocVecEnv), the engine at several N, and PickPlaceEnv alone; with
--backend ray, the Ray backend against the local one at the same worker count."""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.engine import SKILL_FORWARDS
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner


@dataclass(frozen=True)
class BenchRolloutArgs:
    """The benchmark's settings (its flags)."""

    sizes: tuple[int, ...] = setting((2, 8, 16, 32), low=1)  # engine num_envs to measure
    workers: int = setting(2, low=0)  # worker processes
    seconds: float = setting(30.0, above=0)  # measured time per figure
    depth_size: int = setting(64, low=1)  # rendered depth side
    torch_threads: int = setting(2, low=1)  # main-process threads
    groups: tuple[int, ...] = setting((1, 2), low=1)  # lane groups at each N (1: no overlap)
    # what runs the learned skills' ResNet, each measured at every N (engine.skill_forward)
    skill_forwards: tuple[str, ...] = setting(("torch",), choices=SKILL_FORWARDS)
    # ray: the Ray backend against the local one (env-only and the engine at the largest
    # --sizes), instead of the local figures
    backend: str = setting("local", choices=("local", "ray"))
    ray_address: str = ""  # --backend ray: the cluster ('' a Ray instance here, 'auto', host:port)
    out: Path = Path("results/bench_rollout.json")  # the figures' JSON
    json: bool = False  # one JSON object as the last line


class _EnvOnly:
    """A worker slot that steps PickPlaceEnv with random actions (the engine's limit)."""

    def __init__(self, depth_size: int, seed: int) -> None:
        from when2ask_manip.env import PickPlaceEnv

        self.env = PickPlaceEnv(split="train", depth_size=depth_size)
        self.rng = np.random.default_rng(seed)
        self.env.reset(seed=seed)

    def run(self, steps: int) -> int:
        for _ in range(steps):
            _, _, term, trunc, _ = self.env.step(self.rng.uniform(-1, 1, 12))
            if term or trunc:
                self.env.reset(seed=int(self.rng.integers(2**31)))
        return steps

    def close(self) -> None:
        self.env.close()


def _make_mediator_env(depth_size: int, rank: int):
    def thunk():
        import torch

        from when2ask_manip.mediator.tasks.pickplace.env import MediatorEnv
        from when2ask_manip.skills.actor import make_actor

        torch.set_num_threads(1)
        env = MediatorEnv(rule_planner, MediatorConfig(split="train", depth_size=depth_size),
                          skills=make_actor("learned"))
        env.reset(seed=rank)
        return env

    return thunk


def _rate(step, actions, seconds: float, warmup: int) -> float:
    """Mediator (or env) steps per second over `seconds` after `warmup` calls."""
    for _ in range(warmup):
        step(actions())
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        n += step(actions())
    return n / (time.perf_counter() - start)


def stage_shares(venv) -> dict:
    """Each stage's share of the engine's step time since it was made: this process's
    learned-skill forward, planner and other bookkeeping; a worker's own step (physics,
    skills, frames) and its depth render, each the mean over workers; and the rest of the
    wait on the workers (IPC, pickling, the slowest worker's lead). Without lane groups the
    shares sum to 1; with groups the workers' time overlaps the forward."""
    t = venv.timings
    total = t["step_s"]
    lanes = venv.pool.call_all("timings")
    workers = max(1, venv.pool.n_workers)
    busy = sum(lane["busy_s"] for lane in lanes) / workers
    render = sum(lane["render_s"] for lane in lanes) / workers
    return {"forward": t["forward_s"] / total, "planner": t["planner_s"] / total,
            "main_other": (total - t["forward_s"] - t["planner_s"] - t["wait_s"]) / total,
            "worker_step": (busy - render) / total, "render": render / total,
            "ipc_and_wait": max(0.0, t["wait_s"] - busy) / total}


def bench_rollout(sizes: tuple[int, ...] = (2, 8, 16, 32), workers: int = 2,
                  seconds: float = 30.0, depth_size: int = 64, torch_threads: int = 2,
                  seed: int = 0, groups: tuple[int, ...] = (1, 2),
                  skill_forwards: tuple[str, ...] = ("torch",)) -> dict:
    """Learned-actor mediator steps/s with random ask / keep actions: today's path
    (MediatorEnv in SB3's SubprocVecEnv, one env per worker, its skill forward at batch 1
    there) and the engine at each N; and PickPlaceEnv alone with random actions in the same
    workers (the limit: what stepping and rendering cost without any policy). With several
    `groups`, each N also runs in that many lane groups (engine.groups: one group's skill
    forward while the workers step another's); "overlap_gain" is the best grouped figure
    over the ungrouped one at the same N; "stage_shares" where each figure's step time went
    (stage_shares()). Each of `skill_forwards` other than torch ("onnxruntime") measures
    every figure again with that forward ("N/onnxruntime"); "forward_gain" is its ungrouped
    figure over torch's at each N."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv
    from when2ask_manip.worker_pool import SlotFactory, WorkerPool

    rng = np.random.default_rng(seed)
    out: dict = {"machine": platform.platform(), "cpus": os.cpu_count(), "workers": workers,
                 "depth_size": depth_size, "seconds_per_figure": seconds,
                 "torch_threads": torch_threads}

    pool = WorkerPool(SlotFactory(_EnvOnly, (depth_size,), pass_slot=True), workers, workers)
    out["env_only_steps_per_s"] = _rate(
        lambda n: sum(pool.call_all("run", n)), lambda: 20, seconds, 1)
    pool.close()

    base = SubprocVecEnv([_make_mediator_env(depth_size, k) for k in range(workers)])
    base.reset()

    def base_step(a):
        base.step(a)
        return workers

    out["baseline_steps_per_s"] = _rate(base_step, lambda: rng.integers(0, 2, workers),
                                        seconds, 5)
    base.close()

    out["engine"], out["groups"], out["skill_forwards"] = {}, list(groups), list(skill_forwards)
    for n in sizes:
        for forward in skill_forwards:
            for g in groups:
                venv = VecMediatorEnv(rule_planner,
                                      MediatorConfig(split="train", depth_size=depth_size),
                                      actor="learned", seed=seed,
                                      engine=EngineConfig(num_envs=n, workers=workers,
                                                          torch_threads=torch_threads, groups=g,
                                                          skill_forward=forward))
                venv.reset()

                def step(a, venv=venv, n=n):
                    venv.step(a)
                    return n

                key = str(n) + ("" if g == 1 else f"/groups{g}") + \
                    ("" if forward == "torch" else f"/{forward}")
                out["engine"][key] = _rate(step, lambda n=n: rng.integers(0, 2, n), seconds, 5)
                out.setdefault("stage_shares", {})[key] = stage_shares(venv)
                venv.close()
    if len(groups) > 1 and 1 in groups:
        out["overlap_gain"] = {str(n): max(out["engine"][f"{n}/groups{g}"] for g in groups
                                           if g != 1) / out["engine"][str(n)] for n in sizes}
    if "torch" in skill_forwards and 1 in groups:
        out["forward_gain"] = {f"{n}/{f}": out["engine"][f"{n}/{f}"] / out["engine"][str(n)]
                               for n in sizes for f in skill_forwards if f != "torch"}
    best = max(out["engine"].values())
    out["best_ratio"] = best / out["baseline_steps_per_s"]
    out["engine_vs_env_only"] = best / out["env_only_steps_per_s"]
    return out


def bench_backends(workers: int = 2, seconds: float = 30.0, depth_size: int = 64,
                   num_envs: int = 16, torch_threads: int = 2, seed: int = 0,
                   ray_address: str = "") -> dict:
    """The engine's two backends in one run, alternating, at the same worker count: env-only
    steps/s (PickPlaceEnv with random actions in the workers: what the backend itself adds)
    and learned-actor engine steps/s at `num_envs`; "ray_vs_local" is each ratio."""
    from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv
    from when2ask_manip.worker_pool import SlotFactory, make_pool

    rng = np.random.default_rng(seed)
    out: dict = {"machine": platform.platform(), "cpus": os.cpu_count(), "workers": workers,
                 "depth_size": depth_size, "num_envs": num_envs, "seconds_per_figure": seconds,
                 "torch_threads": torch_threads, "env_only": {}, "engine": {}}
    for backend in ("local", "ray", "local", "ray"):  # twice each, in turn: machine noise
        pool = make_pool(SlotFactory(_EnvOnly, (depth_size,), pass_slot=True), workers,
                         workers, backend=backend, ray_address=ray_address)
        rate = _rate(lambda n, pool=pool: sum(pool.call_all("run", n)), lambda: 20, seconds, 1)
        pool.close()
        out["env_only"].setdefault(backend, []).append(rate)
        venv = VecMediatorEnv(rule_planner, MediatorConfig(split="train", depth_size=depth_size),
                              actor="learned", seed=seed,
                              engine=EngineConfig(num_envs=num_envs, workers=workers,
                                                  torch_threads=torch_threads,
                                                  worker_backend=backend,
                                                  ray_address=ray_address))
        venv.reset()

        def step(a, venv=venv):
            venv.step(a)
            return num_envs

        out["engine"].setdefault(backend, []).append(
            _rate(step, lambda: rng.integers(0, 2, num_envs), seconds, 5))
        venv.close()
    out["ray_vs_local"] = {k: max(out[k]["ray"]) / max(out[k]["local"])
                           for k in ("env_only", "engine")}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, BenchRolloutArgs, check_bounds=True, types={"out": Path})
    args = parser.parse_args()
    sizes = args.sizes
    if args.backend == "ray":
        result = bench_backends(max(1, args.workers), args.seconds, args.depth_size,
                                max(sizes), args.torch_threads, ray_address=args.ray_address)
        write_json_atomic(args.out, result)
        print(json.dumps(result, indent=None if args.json else 1))
        return
    result = bench_rollout(sizes, args.workers,
                           args.seconds, args.depth_size, args.torch_threads,
                           groups=args.groups,
                           skill_forwards=args.skill_forwards)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
