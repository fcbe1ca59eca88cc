"""Where an asking policy asks: per option, its ask rate against the option's step and against
the distance to the option's goal, counted in each episode and summed over episodes; what
one ask did (ask_label)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from when2ask_manip.atomic import save_figure_atomic
from when2ask_manip.options import Option
from when2ask_manip.task import PrivilegedState

STEP_BIN = 20  # option steps per bin (time limits: 300-400 steps)
STEP_BINS = 20
DIST_BIN = 0.1  # m per bin
DIST_BINS = 30


def goal_distance(option: Option, state: PrivilegedState) -> float:
    """How far the option is from its sub-goal: the base from its approach pose (Navigate),
    the gripper from the apple (Pick), the apple from the basin centre (Place)."""
    spec = state.spec
    if option is Option.NAVIGATE_TABLE:
        return float(np.linalg.norm(state.base_pose[:2] - spec.table_approach()[:2]))
    if option is Option.NAVIGATE_SINK:
        return float(np.linalg.norm(state.base_pose[:2] - spec.sink_approach()[:2]))
    if option is Option.PICK:
        return float(np.linalg.norm(state.apple_pos - state.ee_pos))
    return float(np.linalg.norm(state.apple_pos - state.sink_center))


class AskHistogram:
    """One episode's counts: for each option, mediator steps and asks per option-step bin and
    per goal-distance bin (the last bin of each holds everything beyond)."""

    def __init__(self) -> None:
        self.counts: dict[str, dict[str, list[int]]] = {}

    def add(self, option: Option, option_step: int, distance: float, asked: bool) -> None:
        c = self.counts.setdefault(option.value, {
            "step_n": [0] * STEP_BINS, "step_asks": [0] * STEP_BINS,
            "dist_n": [0] * DIST_BINS, "dist_asks": [0] * DIST_BINS})
        s = min(option_step // STEP_BIN, STEP_BINS - 1)
        d = min(int(distance / DIST_BIN), DIST_BINS - 1)
        c["step_n"][s] += 1
        c["dist_n"][d] += 1
        c["step_asks"][s] += int(asked)
        c["dist_asks"][d] += int(asked)


def ask_rates(records: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """Summed over episode records (their "ask_hist"): per option, "step" and "dist" ask
    rates per bin (NaN where no step fell) and the step counts behind them."""
    total: dict[str, dict[str, np.ndarray]] = {}
    for r in records:
        for option, c in r.get("ask_hist", {}).items():
            t = total.setdefault(option, {k: np.zeros(len(v)) for k, v in c.items()})
            for k, v in c.items():
                t[k] += np.asarray(v, dtype=float)
    out = {}
    for option, t in total.items():
        with np.errstate(invalid="ignore", divide="ignore"):
            out[option] = {"step": np.where(t["step_n"] > 0, t["step_asks"] / t["step_n"], np.nan),
                           "dist": np.where(t["dist_n"] > 0, t["dist_asks"] / t["dist_n"], np.nan),
                           "step_n": t["step_n"], "dist_n": t["dist_n"]}
    return out


def plot_ask_rates(reports: dict[str, list[dict]], path: Path, min_steps: int = 20) -> None:
    """One row per option: ask rate against the option's step and against the distance to its
    goal, one line per method (bins with fewer than `min_steps` steps left out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = {m: ask_rates(r) for m, r in reports.items()}
    options = [o.value for o in Option if any(o.value in v for v in rates.values())]
    fig, axes = plt.subplots(len(options), 2, figsize=(10, 2.4 * len(options)), squeeze=False)
    steps = (np.arange(STEP_BINS) + 0.5) * STEP_BIN
    dists = (np.arange(DIST_BINS) + 0.5) * DIST_BIN
    for row, option in zip(axes, options, strict=True):
        for method, by_option in rates.items():
            if option not in by_option:
                continue
            r = by_option[option]
            row[0].plot(steps, np.where(r["step_n"] >= min_steps, r["step"], np.nan), "o-",
                        markersize=3, label=method)
            row[1].plot(dists, np.where(r["dist_n"] >= min_steps, r["dist"], np.nan), "o-",
                        markersize=3, label=method)
        row[0].set(ylabel=f"{option}\nask rate", ylim=(-0.03, 1.03))
        row[1].set(ylim=(-0.03, 1.03))
    axes[-1][0].set(xlabel="option step")
    axes[-1][1].set(xlabel="distance to the option's goal (m)")
    axes[0][1].legend(fontsize=8)
    fig.tight_layout()
    save_figure_atomic(fig, path)


def ask_label(before: Option | None, after: Option | None, decision: dict,
              ask_on_termination: bool) -> str:
    """What an ask did, for the overlay: the option it switched from and to (or kept, or
    restarted), and whose ask it was: forced (no option yet, or the option's termination
    test passed, with asks at termination) or the policy's own. `decision` is the ask's
    decision_info(), read before the step's own test updates it."""
    forced = before is None or (ask_on_termination and bool(decision["option_done"]))
    name = lambda o: o.value if o else "-"  # noqa: E731
    if after is not before:
        what = f"{name(before)} -> {name(after)}"
    elif decision["option_done"]:
        what = f"restarts {name(after)}"
    else:
        what = f"keeps {name(after)}"
    return f">> ASK: {what} " + ("(forced)" if forced else "(policy)")
