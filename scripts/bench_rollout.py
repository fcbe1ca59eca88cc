"""Benchmarks the rollout engine: learned-actor mediator steps/s for today's path
(MediatorEnv in SubprocVecEnv), the engine at several N, and PickPlaceEnv alone."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.mediator.bench import bench_rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", default="2,8,16,32", help="engine num_envs to measure")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--seconds", type=float, default=30.0, help="measured time per figure")
    parser.add_argument("--depth-size", type=int, default=64)
    parser.add_argument("--torch-threads", type=int, default=2, help="main-process threads")
    parser.add_argument("--out", type=Path, default=Path("results/bench_rollout.json"))
    parser.add_argument("--json", action="store_true", help="one JSON object as the last line")
    args = parser.parse_args()
    result = bench_rollout(tuple(int(s) for s in args.sizes.split(",")), args.workers,
                           args.seconds, args.depth_size, args.torch_threads)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
