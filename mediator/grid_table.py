"""The paper's Table 1 from MiniGrid evaluate reports: every room and method, pooled over
training seeds, beside the paper's figures."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from when2ask_manip.mediator.methods import BASELINES
from when2ask_manip.skills.chain import wilson_interval

# Table 1 of the paper (Vicuna planners; 5 training seeds x 100 test episodes):
# room -> method -> (interactions, timesteps, success)
PAPER_TABLE1 = {
    "simple-door-key": {"hardcoded": (1.58, 64.9, 0.59), "always": (25.78, 25.78, 1.00),
                        "random": (12.75, 26.55, 1.00), "when2ask": (4.24, 29.20, 1.00)},
    "key-in-box": {"hardcoded": (1.58, 65.49, 0.59), "always": (26.78, 26.78, 1.00),
                   "random": (15.3, 27.46, 1.00), "when2ask": (4.33, 29.01, 1.00)},
    "random-box-key": {"hardcoded": (1.93, 61.71, 0.56), "always": (30.26, 30.26, 0.94),
                       "random": (16.09, 30.2, 0.95), "when2ask": (3.61, 34.41, 0.95)},
    "colored-door-key": {"hardcoded": (2.01, 75.54, 0.43), "always": (61.96, 61.96, 0.49),
                         "random": (23.75, 44.64, 0.81), "when2ask": (3.29, 47.87, 0.83)},
    "moving-obstacle": {"hardcoded": (2.29, 82.36, 0.43), "always": (39.49, 39.49, 0.94),
                        "random": (20.70, 44.90, 0.93), "when2ask": (6.94, 48.63, 0.92)},
}
METHOD_ORDER = (*BASELINES, "when2ask")  # MiniGrid's methods: no Never (no option policy)


def grid_table(reports: list[dict]) -> str:
    """Markdown: per room and method, the success over all episodes of all seeds with its
    95 % Wilson interval, the spread of the per-seed success (min-max), interactions and
    steps per episode, and the paper's figures."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in reports:
        room = r["task"].removeprefix("minigrid-")
        method = r["method"].split(" ")[0]
        groups[room, method].append(r)
    lines = ["| room | method | seeds x episodes | success [95 % CI] | per-seed range | "
             "interactions | steps | paper: success / interactions / steps |",
             "|---|---|---|---|---|---|---|---|"]
    rooms = [room for room in PAPER_TABLE1 if any(k[0] == room for k in groups)]
    for room in rooms:
        for method in METHOD_ORDER:
            runs = groups.get((room, method))
            if not runs:
                continue
            eps = [e for r in runs for e in r["episodes"]]
            hits = sum(e["success"] for e in eps)
            lo, hi = wilson_interval(hits, len(eps))
            per_seed = [np.mean([e["success"] for e in r["episodes"]]) for r in runs]
            paper = PAPER_TABLE1[room].get(method)
            paper_text = (f"{paper[2]:.0%} / {paper[0]:.2f} / {paper[1]:.1f}" if paper
                          else "-")
            lines.append(
                f"| {room} | {method} | {len(runs)} x {len(eps) // len(runs)} | "
                f"{hits / len(eps):.1%} [{lo:.0%}, {hi:.0%}] | "
                f"{min(per_seed):.0%}-{max(per_seed):.0%} | "
                f"{np.mean([e['interactions'] for e in eps]):.2f} | "
                f"{np.mean([e['steps'] for e in eps]):.1f} | {paper_text} |")
    return "\n".join(lines)
