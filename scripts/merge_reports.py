"""Merges evaluate reports of one method over consecutive episode ranges into one report
(e.g. a 100-episode run and `--seed 100 --episodes 150` into episodes 0-249)."""

from __future__ import annotations

import argparse
import gzip
import json
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_atomic
from when2ask_manip.config_args import add_config_args
from when2ask_manip.mediator.results_table import load_report, merge_reports


@dataclass(frozen=True)
class MergeReportsArgs:
    """The script's settings (its flags besides the reports)."""

    out: Path | None = None  # the merged report (.json, or .json.gz to gzip it)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("reports", nargs="+", type=Path, help="evaluate --json files "
                        "(.json or .json.gz) of the same method and settings")
    add_config_args(parser, MergeReportsArgs, types={"out": Path}, required=("out",))
    args = parser.parse_args()
    try:
        merged = merge_reports([load_report(p) for p in args.reports])
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    data = (json.dumps(merged, indent=1) + "\n").encode()
    if args.out.suffix == ".gz":
        data = gzip.compress(data, compresslevel=9, mtime=0)
    write_atomic(args.out, lambda tmp: Path(tmp).write_bytes(data), suffix=args.out.suffix)
    s = merged["summary"]
    print(f"{merged['method']}: {len(merged['episodes'])} episodes (seeds "
          f"{merged['seed']}..{merged['seed'] + len(merged['episodes']) - 1}), Stage3 "
          f"{100 * s['stage3_success']['mean']:.1f} %, interactions "
          f"{s['interactions']['mean']:.2f}; wrote {args.out}")


if __name__ == "__main__":
    main()
