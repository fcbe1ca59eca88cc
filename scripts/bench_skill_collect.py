"""Benchmarks skill PPO collection: gymnasium's vector env against the rollout engine's pool."""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

from bench_skill import bench_collect  # the sibling script (scripts/ is on sys.path)

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.config_args import add_config_args, setting


@dataclass(frozen=True)
class BenchSkillCollectArgs:
    """The script's own settings (its flags)."""

    skill: str = setting("pick", choices=("navigate", "pick", "place"))  # the skill collected
    depth_size: int = setting(128, low=1)  # rendered depth side
    steps: int = setting(512, low=1)  # env steps per case
    pool_envs: str = "8,16"  # engine env counts, comma-separated
    workers: int = setting(2, low=0)  # engine worker processes
    labels: bool = False  # the expert labels each step
    out: Path = Path("results/bench_skill_collect.json")  # the timings' JSON


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    add_config_args(parser, BenchSkillCollectArgs, check_bounds=True, types={"out": Path})
    args = parser.parse_args()
    result = bench_collect(args.skill, args.depth_size, args.steps,
                           tuple(int(n) for n in args.pool_envs.split(",")), args.workers,
                           labels=args.labels)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
