"""Where and why each method asks, from evaluate's JSON files: per option, the ask rate
against the option's step and the distance to its goal (a PNG), and how the episodes each
method loses end (a Markdown table)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_text_atomic
from when2ask_manip.config_args import add_config_args
from when2ask_manip.mediator.results_table import ends_table, load_report
from when2ask_manip.mediator.tasks.pickplace.asks import plot_ask_rates


@dataclass(frozen=True)
class AskAnalysisArgs:
    """The script's settings (its flags besides the reports)."""

    png: Path = Path("results/ask_rates.png")  # the ask-rate figure
    ends: Path | None = None  # also write the ends table here


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results", nargs="+", type=Path, help="evaluate --json files")
    add_config_args(parser, AskAnalysisArgs, types={"png": Path, "ends": Path})
    args = parser.parse_args()
    reports = {}
    for path in args.results:
        try:
            report = load_report(path)
        except (ValueError, FileNotFoundError) as err:
            parser.error(str(err))
        if not any("ask_hist" in e for e in report["episodes"]):
            parser.error(f"{path} has no ask counts (written before they were recorded); "
                         "evaluate it again")
        reports[report["method"]] = report
    args.png.parent.mkdir(parents=True, exist_ok=True)
    plot_ask_rates({m: r["episodes"] for m, r in reports.items()}, args.png)
    table = ends_table(reports)
    print(table)
    print(f"wrote {args.png}")
    if args.ends:
        write_text_atomic(args.ends, table + "\n")


if __name__ == "__main__":
    main()
