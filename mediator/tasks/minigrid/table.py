"""The paper's Table 1 from MiniGrid evaluate reports: every room and method, pooled over
training seeds, beside the paper's figures."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from when2ask_manip.mediator.methods import BASELINES
from when2ask_manip.mediator.paired_test import paired_test
from when2ask_manip.mediator.results_table import matched, union_episodes
from when2ask_manip.minigrid.names import TASK_PREFIX, parse_task_name
from when2ask_manip.stats import wilson_interval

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
PAIRED_REFERENCES = ("hardcoded", "onchange")  # the p column's references (the rules to beat)


def grid_table(reports: list[dict]) -> str:
    """Markdown: per room and method, the success over all episodes of all seeds with its
    95 % Wilson interval, the spread of the per-seed success (min-max), interactions and
    steps per episode, the paper's figures, and McNemar's exact p on success against each of
    PAIRED_REFERENCES on the same episodes, the largest over the method's runs (each run
    against the reference's run of the same seed, or its one run)."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in reports:
        room = r["task"].removeprefix(TASK_PREFIX)  # with its options' version, if not 1
        method = r["method"].split(" ")[0]
        groups[room, method].append(r)
    lines = ["| room | method | seeds x episodes | success [95 % CI] | per-seed range | "
             "interactions | steps | paper: success / interactions / steps | "
             f"p vs {' / '.join(PAIRED_REFERENCES)} |",
             "|---|---|---|---|---|---|---|---|---|"]
    rooms = sorted({k[0] for k in groups}, key=lambda label: (
        list(PAPER_TABLE1).index(parse_task_name(TASK_PREFIX + label)[0]), label))
    refs = PAIRED_REFERENCES
    for room in rooms:
        for method in METHOD_ORDER:
            runs = groups.get((room, method))
            if not runs:
                continue
            eps = [e for r in runs for e in r["episodes"]]
            hits = sum(e["success"] for e in eps)
            lo, hi = wilson_interval(hits, len(eps))
            per_seed = [np.mean([e["success"] for e in r["episodes"]]) for r in runs]
            paper = PAPER_TABLE1[parse_task_name(TASK_PREFIX + room)[0]].get(method)
            paper_text = (f"{paper[2]:.0%} / {paper[0]:.2f} / {paper[1]:.1f}" if paper
                          else "-")
            lines.append(
                f"| {room} | {method} | {len(runs)} x {len(eps) // len(runs)} | "
                f"{hits / len(eps):.1%} [{lo:.0%}, {hi:.0%}] | "
                f"{min(per_seed):.0%}-{max(per_seed):.0%} | "
                f"{np.mean([e['interactions'] for e in eps]):.2f} | "
                f"{np.mean([e['steps'] for e in eps]):.1f} | {paper_text} | "
                f"{' / '.join(_largest_p(runs, groups.get((room, ref), [])) for ref in refs)} |")
        best = best_of(groups, room)
        if best is not None:
            per_seed, n = best
            hits = sum(sum(v) for v in per_seed.values())
            lo, hi = wilson_interval(hits, n * len(per_seed))
            rates = [np.mean(v) for v in per_seed.values()]
            lines.append(f"| {room} | best-of | {len(per_seed)} x {n} | "
                         f"{hits / (n * len(per_seed)):.1%} [{lo:.0%}, {hi:.0%}] | "
                         f"{min(rates):.0%}-{max(rates):.0%} | - | - | - | - |")
    return "\n".join(lines)


def best_of(groups: dict[tuple[str, str], list[dict]], room: str
            ) -> tuple[dict[int, list[bool]], int] | None:
    """The best-of row of a room (no new episodes): per training seed, an episode counts as
    solved if any baseline solved it in that seed's runs; a baseline run only once (as
    OnChange, whose rule draws nothing) stands for every seed. Returns ({seed: solved per
    episode}, episodes) or None without two baselines on the same episodes."""
    runs = {m: {r["seed"]: r for r in groups.get((room, m), [])} for m in BASELINES}
    runs = {m: by_seed for m, by_seed in runs.items() if by_seed}
    if len(runs) < 2:
        return None
    seeds = sorted({s for by_seed in runs.values() for s in by_seed})
    episodes = None
    per_seed: dict[int, list[bool]] = {}
    for s in seeds:
        chosen = [_run_of_seed(by_seed, s) for by_seed in runs.values()]
        chosen = [r for r in chosen if r is not None]
        keys = [[e["seed"] for e in r["episodes"]] for r in chosen]
        if any(k != keys[0] for k in keys):
            raise ValueError(f"{room}: the baselines of seed {s} ran different episodes; "
                             "best-of needs the same ones")
        episodes = len(keys[0])
        per_seed[s] = [e["success"] for e in
                       union_episodes([r["episodes"] for r in chosen], ("success",))]
    return per_seed, episodes


def _largest_p(runs: list[dict], references: list[dict]) -> str:
    """The largest McNemar exact p (success) of `runs` against `references` over the runs,
    each paired by episode seed with the reference run of its seed (or the one reference
    run); '-' for the reference itself, without one, or on other episodes."""
    if not references or runs[0]["method"].split(" ")[0] == \
            references[0]["method"].split(" ")[0]:
        return "-"
    by_seed = {r["seed"]: r for r in references}
    ps = []
    for run in runs:
        ref = _run_of_seed(by_seed, run["seed"])
        if ref is None:
            return "-"
        ours, theirs = matched(run["episodes"], ref["episodes"])
        if len(ours) < len(run["episodes"]):
            return "-"
        ps.append(paired_test(ours, theirs, key="success")["p_value"])
    p = max(ps)
    return f"{p:.2g}" if p >= 1e-4 else "<1e-4"


def _run_of_seed(by_seed: dict[int, dict], seed: int) -> dict | None:
    """A method's run of training seed `seed`; a method run only once (a rule, which draws
    nothing) stands for every seed; None if neither."""
    if seed in by_seed:
        return by_seed[seed]
    return next(iter(by_seed.values())) if len(by_seed) == 1 else None
