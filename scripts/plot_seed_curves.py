"""Plots the training curves of several train-mediator runs (e.g. seeds) in one PNG."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.config_args import add_config_args, setting
from when2ask_manip.mediator.seed_curves import plot_seed_curves


@dataclass(frozen=True)
class PlotSeedCurvesArgs:
    """The script's settings (its flags besides the runs)."""

    png: Path | None = None  # figure to write
    window: int = setting(50, low=1)  # running-mean episodes
    title: str = ""  # figure title


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("runs", nargs="+", help="LABEL=OUT_DIR of each run (its curves.json)")
    add_config_args(parser, PlotSeedCurvesArgs, check_bounds=True, types={"png": Path},
                    required=("png",))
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
