"""Benchmarks skill PPO collection: gymnasium's vector env against the rollout engine's pool."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench_skill import bench_collect  # the sibling script (scripts/ is on sys.path)

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.cli.args import nonneg_int, positive_int


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--skill", default="pick", help="navigate, pick or place")
    parser.add_argument("--depth-size", type=positive_int, default=128, help="rendered depth side")
    parser.add_argument("--steps", type=positive_int, default=512, help="env steps per case")
    parser.add_argument("--pool-envs", default="8,16", help="engine env counts, comma-separated")
    parser.add_argument("--workers", type=nonneg_int, default=2, help="engine worker processes")
    parser.add_argument("--labels", action="store_true", help="the expert labels each step")
    parser.add_argument("--out", type=Path, default=Path("results/bench_skill_collect.json"))
    args = parser.parse_args()
    result = bench_collect(args.skill, args.depth_size, args.steps,
                           tuple(int(n) for n in args.pool_envs.split(",")), args.workers,
                           labels=args.labels)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
