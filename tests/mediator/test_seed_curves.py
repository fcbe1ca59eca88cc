"""Several runs' training curves plot into one PNG; a folder without curves is named."""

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
    plot_seed_curves(runs, png, window=10, title="t")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(FileNotFoundError, match="no curves.json"):
        plot_seed_curves({"x": tmp_path / "missing"}, png)
