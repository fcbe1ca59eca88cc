"""Training curves of several seeds of one asking-policy recipe in one figure (paper, Fig. 4)."""

from __future__ import annotations

import json
from pathlib import Path

from when2ask_manip.atomic import save_figure_atomic
from when2ask_manip.mediator.trainer import smoothed_curves


def plot_seed_curves(runs: dict[str, Path], path: Path, window: int = 50,
                     title: str = "") -> None:
    """Stage3 success and interactions per episode against training episodes, a running mean
    over `window` episodes, one line per run (label -> its out_dir with curves.json)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    missing = [str(d) for d in runs.values() if not (Path(d) / "curves.json").is_file()]
    if missing:
        raise FileNotFoundError(f"no curves.json in {missing}: give train-mediator out dirs")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    for label, run in runs.items():
        sm = smoothed_curves(json.loads((Path(run) / "curves.json").read_text()), window)
        ax1.plot(sm["episodes"], sm["stage3"], label=label)
        ax2.plot(sm["episodes"], sm["interactions"], label=label)
    ax1.set(xlabel="training episodes", ylabel=f"Stage3 success (last {window} episodes)",
            ylim=(0, 1.05))
    ax2.set(xlabel="training episodes", ylabel="interactions / episode")
    ax1.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path)
