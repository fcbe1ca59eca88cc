"""Benchmarks the local planner: uncached ms/query of the default path vs plain transformers."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.planner.bench import bench_planner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=None,
                        help="torch threads (default: torch's)")
    parser.add_argument("--rounds", type=int, default=2, help="passes over the 76 queries")
    parser.add_argument("--out", type=Path, default=Path("results/bench_planner.json"))
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds {args.rounds}: must be at least 1")
    result = bench_planner(threads=args.threads, rounds=args.rounds)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
