"""Benchmarks PickPlaceEnv (depth 128/256, physics only) against robosuite's stock Lift env."""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from when2ask_manip.config_args import add_config_args, config_from_args, setting
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.specs import write_json_atomic


@dataclass(frozen=True)
class BenchConfig:
    """What bench_env measures."""

    steps: int = setting(400, low=1)  # timed steps per PickPlaceEnv case (after warm-up)
    robosuite_steps: int = setting(60, low=1)  # timed steps per robosuite case (~10-50x slower)
    sizes: tuple[int, ...] = setting((128, 256), low=1)  # depth image sizes
    one_core: bool = True  # pin the process to one CPU core (the goal is stated per core)
    robosuite: bool = True  # also measure robosuite's stock env (set False if not installed)


def _time_steps(step, reset, n: int, warmup: int = 10) -> float:
    """Steps per second of `step()` over n steps, resetting whenever an episode ends."""
    reset()
    for _ in range(warmup):
        if step():
            reset()
    start = time.perf_counter()
    for _ in range(n):
        if step():
            reset()
    return n / (time.perf_counter() - start)


def bench_pickplace(depth_size: int | None, steps: int, seed: int = 0) -> float:
    """Random-action steps/s of PickPlaceEnv; depth_size None = physics only (no camera)."""
    env = PickPlaceEnv(use_depth=depth_size is not None, depth_size=depth_size or 256)
    rng = np.random.default_rng(seed)

    def step() -> bool:
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 12))
        return terminated or truncated

    rate = _time_steps(step, lambda: env.reset(seed=seed), steps)
    env.close()
    return rate


def bench_robosuite(depth_size: int, steps: int, seed: int = 0) -> float:
    """Random-action steps/s of robosuite 1.5.2's Lift with PandaOmron and one depth camera."""
    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    import robosuite

    env = robosuite.make(
        "Lift", robots="PandaOmron", has_renderer=False, has_offscreen_renderer=True,
        use_camera_obs=True, camera_names="robot0_robotview", camera_heights=depth_size,
        camera_widths=depth_size, camera_depths=True, control_freq=20, horizon=100_000)
    rng = np.random.default_rng(seed)
    low, high = env.action_spec

    def step() -> bool:
        _, _, done, _ = env.step(rng.uniform(low, high))
        return bool(done)

    rate = _time_steps(step, env.reset, steps, warmup=3)
    env.close()
    return rate


def run_bench(config: BenchConfig) -> dict:
    """All cases in one process, so the ratios compare like with like on a noisy machine."""
    if config.one_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    rows = {"physics_only": bench_pickplace(None, config.steps)}
    for size in config.sizes:
        rows[f"pickplace_depth{size}"] = bench_pickplace(size, config.steps)
        if config.robosuite:
            rows[f"robosuite_lift_depth{size}"] = bench_robosuite(size, config.robosuite_steps)
    ratios = {f"speedup_depth{s}": rows[f"pickplace_depth{s}"] / rows[f"robosuite_lift_depth{s}"]
              for s in config.sizes if config.robosuite}
    return {"steps_per_s": rows, "ratios": ratios, "one_core": config.one_core,
            "machine": f"{platform.node()} {platform.processor() or platform.machine()}, "
                       f"{os.cpu_count()} cores", "date": time.strftime("%Y-%m-%d")}


def format_bench(result: dict) -> str:
    lines = [f"{'case':<26} {'steps/s':>9}"]
    lines += [f"{k:<26} {v:>9.1f}" for k, v in result["steps_per_s"].items()]
    lines += [f"{k:<26} {v:>8.1f}x" for k, v in result["ratios"].items()]
    return "\n".join(lines)


@dataclass(frozen=True)
class BenchEnvArgs:
    """The script's settings (its flags: the benchmark's, flat, and where it writes)."""

    bench: BenchConfig = BenchConfig()  # what is measured
    out: Path = Path("results/bench_env.json")  # the figures' JSON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, BenchEnvArgs, check_bounds=True, types={"out": Path},
                    aliases={"--all-cores": ("bench.one_core", False)})
    args = config_from_args(BenchEnvArgs, parser.parse_args())
    result = run_bench(args.bench)
    print(format_bench(result))
    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
