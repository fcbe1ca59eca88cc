"""Several runs' training curves plot into one PNG, with each run's held-out validation where it
has one; a folder without curves is named."""

from __future__ import annotations

import json

import pytest

from when2ask_manip.mediator.seed_curves import plot_seed_curves


def _run(path, stage3: float):
    path.mkdir()
    curves = [{"step": 128 * (k + 1), "episodes": 2, "stage1": stage3, "stage2": stage3,
               "stage3": stage3, "interactions": 10.0 - k} for k in range(30)]
    (path / "curves.json").write_text(json.dumps(curves))
    return path


def test_plot_seed_curves(tmp_path):
    runs = {"seed 0": _run(tmp_path / "a", 0.5), "seed 1": _run(tmp_path / "b", 0.25)}
    png = tmp_path / "seeds.png"
    assert plot_seed_curves(runs, png, window=10, title="t") == {}  # no validation.json
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "b" / "validation.json").write_text(json.dumps([
        {"step": 0, "train_episodes": 0, "episodes": 50, "stage3": 0.7, "interactions": 400.0},
        {"step": 3840, "train_episodes": 60, "episodes": 50, "stage3": 0.8,
         "interactions": 17.0}]))
    assert plot_seed_curves(runs, png, window=10) == {"seed 1": [(0, 0.7, 400.0),
                                                                  (60, 0.8, 17.0)]}
    with pytest.raises(FileNotFoundError, match="no curves.json"):
        plot_seed_curves({"x": tmp_path / "missing"}, png)
