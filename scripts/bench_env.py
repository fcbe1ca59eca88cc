"""Benchmarks PickPlaceEnv (depth 128/256, physics only) against robosuite's stock Lift env."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from when2ask_manip.bench import BenchConfig, format_bench, run_bench
from when2ask_manip.specs import write_json_atomic


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=BenchConfig.steps)
    parser.add_argument("--robosuite-steps", type=int, default=BenchConfig.robosuite_steps)
    parser.add_argument("--all-cores", action="store_true", help="do not pin to one core")
    parser.add_argument("--no-robosuite", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("results/bench_env.json"))
    args = parser.parse_args()
    result = run_bench(BenchConfig(steps=args.steps, robosuite_steps=args.robosuite_steps,
                                   one_core=not args.all_cores, robosuite=not args.no_robosuite))
    print(format_bench(result))
    write_json_atomic(args.out, result)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
