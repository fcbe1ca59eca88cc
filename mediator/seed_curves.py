"""Training curves of several seeds of one asking-policy recipe in one figure (paper, Fig. 4)."""

from __future__ import annotations

import json
from pathlib import Path

from when2ask_manip.atomic import save_figure_atomic
from when2ask_manip.mediator.trainer import smoothed_curves


def plot_seed_curves(runs: dict[str, Path], path: Path, window: int = 50,
                     title: str = "") -> dict[str, list[tuple[int, float, float]]]:
    """Stage3 success and interactions per episode against training episodes, a running mean
    over `window` episodes, one line per run (label -> its out_dir with curves.json); where a
    run has validation.json, its held-out argmax policy's Stage3 and interactions as markers
    in the run's colour. Returns those markers: label -> [(training episodes, Stage3,
    interactions)]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    missing = [str(d) for d in runs.values() if not (Path(d) / "curves.json").is_file()]
    if missing:
        raise FileNotFoundError(f"no curves.json in {missing}: give train-mediator out dirs")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.5))
    held_out: dict[str, list[tuple[int, float, float]]] = {}
    for label, run in runs.items():
        sm = smoothed_curves(json.loads((Path(run) / "curves.json").read_text()), window)
        (line,) = ax1.plot(sm["episodes"], sm["stage3"], label=label)
        ax2.plot(sm["episodes"], sm["interactions"], label=label)
        val_path = Path(run) / "validation.json"
        if val_path.is_file():
            rows = json.loads(val_path.read_text())
            held_out[label] = [(int(r["train_episodes"]), float(r["stage3"]),
                                float(r["interactions"])) for r in rows]
            x = [v[0] for v in held_out[label]]
            style = {"color": line.get_color(), "marker": "o", "markersize": 4,
                     "linestyle": "none"}
            ax1.plot(x, [v[1] for v in held_out[label]], **style)
            ax2.plot(x, [v[2] for v in held_out[label]], **style)
    ax1.set(xlabel="training episodes", ylabel=f"Stage3 success (last {window} episodes)",
            ylim=(0, 1.05))
    ax2.set(xlabel="training episodes", ylabel="interactions / episode")
    if held_out:
        ax2.set_yscale("log")  # a fresh policy's held-out asks can be ~25x its trained ones
        ax1.set_title("lines: training episodes; dots: held-out argmax", fontsize=8)
    ax1.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    return held_out
