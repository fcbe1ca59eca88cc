"""Plots the training curves of several train-mediator runs (e.g. seeds) in one PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

from when2ask_manip.mediator.seed_curves import plot_seed_curves


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", help="LABEL=OUT_DIR of each run (its curves.json)")
    parser.add_argument("--png", type=Path, required=True, help="figure to write")
    parser.add_argument("--window", type=int, default=50, help="running-mean episodes")
    parser.add_argument("--title", default="", help="figure title")
    args = parser.parse_args()
    runs = {}
    for item in args.runs:
        label, sep, out = item.partition("=")
        if not sep:
            parser.error(f"{item!r} is not LABEL=OUT_DIR")
        runs[label] = Path(out)
    plot_seed_curves(runs, args.png, args.window, args.title)
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
