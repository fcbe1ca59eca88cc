"""The paper's Table 2 (stage success and interactions per method) from evaluate's JSON files."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from when2ask_manip.mediator.paired_test import paired_test

REFERENCE = "hardcoded"  # the paired test compares each method with this one, on Stage3


SUMMARY_KEYS = ("stage1_success", "stage2_success", "stage3_success", "interactions", "steps",
                "llm_wall_s")
TASK_SUMMARY_KEYS = ("success", "interactions", "steps", "llm_wall_s")  # MiniGrid reports


def load_report(path: Path) -> dict:
    """One `evaluate --json` file, checked: a ValueError naming the file and what is wrong."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path} is a directory; give evaluate --json result files")
    if not path.is_file():
        raise FileNotFoundError(f"result file {path} does not exist")
    try:
        report = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path} is not JSON ({err})") from err
    if not isinstance(report, dict):
        raise ValueError(f"{path} holds a JSON {type(report).__name__}, not an evaluate report")
    missing = [k for k in ("method", "episodes", "summary") if k not in report]
    summary = report.get("summary")
    if not missing and isinstance(summary, dict):
        keys = TASK_SUMMARY_KEYS if str(report.get("task", "")).startswith("minigrid-") \
            else SUMMARY_KEYS
        missing = [f"summary.{k}" for k in keys if k not in summary]
    if missing or not isinstance(report["episodes"], list):
        raise ValueError(f"{path} is not an evaluate --json report: missing "
                         f"{missing or ['a list of episodes']}")
    return report


def _rate(summary: dict, key: str) -> str:
    lo, hi = summary[key]["ci95"]
    return f"{100 * summary[key]['mean']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def row_labels(reports: list[dict]) -> list[str]:
    """Each report's method; a method given more than once (e.g. several training seeds) is
    told apart by its checkpoint's folder (else its position)."""
    counts: dict[str, int] = {}
    for r in reports:
        counts[r["method"]] = counts.get(r["method"], 0) + 1
    out = []
    for k, r in enumerate(reports):
        if counts[r["method"]] == 1:
            out.append(r["method"])
        else:
            ckpt = r.get("checkpoint")
            out.append(f"{r['method']} ({Path(ckpt).parent.name if ckpt else f'#{k + 1}'})")
    return out


def results_table(reports: list[dict]) -> tuple[str, str]:
    """(Markdown, CSV) with one row per method: Stage1/2/3 success with 95 % intervals,
    interactions, steps and LLM wall time per episode; with a Hard-coded report among them on
    the same episodes, also each method's McNemar exact p-value on Stage3 against it."""
    header = ["method", "episodes", "Stage1", "Stage2", "Stage3", "interactions", "steps",
              "LLM s/episode"]
    reference = next((r for r in reports if r["method"] == REFERENCE), None)
    if reference is not None:
        header.append(f"Stage3 p vs {REFERENCE}")
    rows = []
    for r, label in zip(reports, row_labels(reports), strict=True):
        s = r["summary"]
        row = [label, str(len(r["episodes"])), _rate(s, "stage1_success"),
               _rate(s, "stage2_success"), _rate(s, "stage3_success"),
               f"{s['interactions']['mean']:.2f}", f"{s['steps']['mean']:.0f}",
               f"{s['llm_wall_s']['mean']:.2f}"]
        if reference is not None:
            row.append(_p_value(r, reference))
        rows.append(row)
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(row) + " |" for row in rows]
    md += ["", "Brackets: 95 % Wilson intervals over the episodes."
           + (f" p: McNemar's exact test on Stage3 against {REFERENCE} on the same episodes "
              "(episodes only this method / only the reference reached Stage3)."
              if reference is not None else "")]
    return "\n".join(md), _csv(reports, reference)


def _csv(reports: list[dict], reference: dict | None) -> str:
    """The same table with every number in its own column (rates in [0, 1])."""
    header = ["method", "episodes"]
    for k in (1, 2, 3):
        header += [f"stage{k}", f"stage{k}_ci95_low", f"stage{k}_ci95_high"]
    header += ["interactions", "steps", "llm_s_per_episode"]
    if reference is not None:
        header += [f"stage3_p_vs_{REFERENCE}", "stage3_only_this", f"stage3_only_{REFERENCE}"]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    for r, label in zip(reports, row_labels(reports), strict=True):
        s = r["summary"]
        row: list = [label, len(r["episodes"])]
        for k in (1, 2, 3):
            rate = s[f"stage{k}_success"]
            row += [rate["mean"], *rate["ci95"]]
        row += [s["interactions"]["mean"], s["steps"]["mean"], s["llm_wall_s"]["mean"]]
        if reference is not None:
            test = None
            if r is not reference:
                try:
                    test = paired_test(r["episodes"], reference["episodes"])
                except ValueError:
                    test = None
            row += ["", "", ""] if test is None else [test["p_value"], test["only_a"],
                                                       test["only_b"]]
        writer.writerow(row)
    return buf.getvalue()


def _p_value(report: dict, reference: dict) -> str:
    """McNemar's exact p on Stage3 (the same episodes), '-' for the reference itself or
    for evaluations of other episodes."""
    if report is reference:
        return "-"
    try:
        test = paired_test(report["episodes"], reference["episodes"])
    except ValueError:
        return "n/a (other episodes)"
    return f"{test['p_value']:.3g} ({test['only_a']} vs {test['only_b']})"
