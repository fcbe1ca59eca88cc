"""The headroom of one skill regime from its evaluate reports: Table 2 with the best-of row,
best-of and oracle minus Hard-coded (paired 95 % intervals, on the episodes both ran), and
how each method's lost episodes ended. Writes table.md and headroom.json beside the reports."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from when2ask_manip.atomic import write_json_atomic, write_text_atomic
from when2ask_manip.config_args import add_config_args
from when2ask_manip.mediator.paired_test import paired_difference
from when2ask_manip.mediator.results_table import (
    best_of,
    ends_table,
    load_report,
    matched,
    results_table,
    row_labels,
)


def headroom(reports: list[dict]) -> dict:
    """Per row other than Hard-coded: its Stage3 minus Hard-coded's on the shared episodes."""
    hc = next(r for r in reports if r["method"] == "hardcoded")
    rows = [*reports]
    union = best_of(reports)
    if union is not None:
        rows.append(union)
    out = {}
    for r, label in zip(rows, row_labels(rows), strict=True):
        if r is hc:
            continue
        a, b = matched(r["episodes"], hc["episodes"])
        out[label] = paired_difference(a, b)
    return out


def oracle_reach(oracle: dict, hardcoded: dict) -> dict:
    """Why the oracle mends or leaves each of Hard-coded's lost episodes (on the oracle's
    episodes): "no_candidate" (the planner named the running option at every check, so no
    ask could change the option), "no_better_switch" (switching at some candidate was tried
    and never beat keeping), "mended"; each split by how Hard-coded's episode ended."""
    a, b = matched(oracle["episodes"], hardcoded["episodes"])
    out: dict[str, dict[str, int]] = {"no_candidate": {}, "no_better_switch": {}, "mended": {}}
    for o, h in zip(a, b, strict=True):
        if h["stage3"]:
            continue
        kind = ("mended" if o["stage3"] else "no_candidate" if o["oracle_rollouts"] == 1
                else "no_better_switch")
        out[kind][h["end"]] = out[kind].get(h["end"], 0) + 1
    return out


@dataclass(frozen=True)
class HeadroomTableArgs:
    """The script's settings (its flags besides the reports)."""

    # where table.md and headroom.json go (None: the first report's folder)
    out_dir: Path | None = None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("results", nargs="+", type=Path, help="evaluate --json files of one "
                        "regime, Hard-coded among them")
    add_config_args(parser, HeadroomTableArgs, types={"out_dir": Path})
    args = parser.parse_args()
    try:
        reports = [load_report(p) for p in args.results]
    except (ValueError, FileNotFoundError) as err:
        parser.error(str(err))
    if not any(r["method"] == "hardcoded" for r in reports):
        parser.error("give the Hard-coded report too: the headroom is measured against it")
    rules = {r.get("skill_rules") for r in reports}
    if len(rules) > 1:
        parser.error(f"the reports mix skill regimes {sorted(map(str, rules))}: one at a time")
    diffs = headroom(reports)
    md, _ = results_table(reports)
    lines = [md, "", "Stage3 minus Hard-coded on the same episodes (paired 95 % Wald "
             "interval; episodes only this row / only Hard-coded reached Stage3):", "",
             "| row | episodes | Stage3 - Hard-coded | only it / only Hard-coded |",
             "|---|---|---|---|"]
    for m, d in diffs.items():
        lo, hi = d["ci95"]
        lines.append(f"| {m} | {d['episodes']} | {100 * d['diff']:+.1f} points "
                     f"[{100 * lo:+.1f}, {100 * hi:+.1f}] | {d['only_a']} / {d['only_b']} |")
    labelled = dict(zip(row_labels(reports), reports, strict=True))
    lines += ["", "How the episodes ended:", "", ends_table(labelled)]
    oracle = next((r for r in reports if r["method"] == "oracle"), None)
    reach = None
    if oracle is not None:
        hc = next(r for r in reports if r["method"] == "hardcoded")
        reach = oracle_reach(oracle, hc)
        lines += ["", "Hard-coded's lost episodes among the oracle's, by what the oracle could "
                  "do (no candidate: the planner named the running option at every check):",
                  "", "| | " + " | ".join(reach) + " |", "|---" * (len(reach) + 1) + "|"]
        ends = sorted({e for d in reach.values() for e in d})
        lines += [f"| {e} | " + " | ".join(str(d.get(e, 0)) for d in reach.values()) + " |"
                  for e in ends]
        lines.append("| all | " + " | ".join(str(sum(d.values())) for d in reach.values())
                     + " |")
    text = "\n".join(lines)
    out = args.out_dir or args.results[0].parent
    write_text_atomic(out / "table.md", text + "\n")
    write_json_atomic(out / "headroom.json", {"skill_rules": rules.pop(), "headroom": diffs,
                                              "oracle_reach": reach})
    print(text)
    print(f"wrote {out / 'table.md'} and {out / 'headroom.json'}")


if __name__ == "__main__":
    main()
