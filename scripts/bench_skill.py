"""Benchmarks the skill policy: inference ms/step, training samples/s, collection steps/s."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic
from when2ask_manip.skills.bench import bench_skill


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--out", type=Path, default=Path("results/bench_skill.json"))
    args = parser.parse_args()
    result = bench_skill(threads=args.threads)
    write_json_atomic(args.out, result)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
