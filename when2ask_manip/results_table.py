"""The paper's Table 2 (stage success and interactions per method) from evaluate's JSON files."""

from __future__ import annotations

import csv
import io


def _rate(summary: dict, key: str) -> str:
    lo, hi = summary[key]["ci95"]
    return f"{100 * summary[key]['mean']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def results_table(reports: list[dict]) -> tuple[str, str]:
    """(Markdown, CSV) with one row per method: Stage1/2/3 success with 95 % intervals,
    interactions, steps and LLM wall time per episode."""
    header = ["method", "episodes", "Stage1", "Stage2", "Stage3", "interactions", "steps",
              "LLM s/episode"]
    rows = []
    for r in reports:
        s = r["summary"]
        rows.append([r["method"], str(len(r["episodes"])), _rate(s, "stage1_success"),
                     _rate(s, "stage2_success"), _rate(s, "stage3_success"),
                     f"{s['interactions']['mean']:.2f}", f"{s['steps']['mean']:.0f}",
                     f"{s['llm_wall_s']['mean']:.2f}"])
    md = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    md += ["| " + " | ".join(row) + " |" for row in rows]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    return "\n".join(md), buf.getvalue()
