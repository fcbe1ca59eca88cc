"""The when2ask-manip CLI: the demo job end to end, and bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys

import imageio.v3 as iio
import pytest

from when2ask_manip.cli import main


def test_demo_writes_results_and_video(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--episodes", "2", "--out-dir", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Stage1" in printed and "Stage3" in printed and str(out / "results.json") in printed
    results = json.loads((out / "results.json").read_text())
    assert results["episodes"] == 2 and len(results["per_episode"]) == 2
    assert 0.0 <= results["stage3"] <= 1.0
    assert results["stage3"] == sum(r["stage3"] for r in results["per_episode"]) / 2
    frames = iio.imread(out / "episode_000.mp4", index=None)
    assert frames.shape[0] == results["per_episode"][0]["steps"] // 2  # every 2nd step
    assert frames.shape[-1] == 3


def test_render_scene(tmp_path):
    out = tmp_path / "scene.png"
    assert main(["render-scene", "--width", "320", "--height", "240", "--out", str(out)]) == 0
    image = iio.imread(out)
    assert image.shape == (240, 320, 3) and image.std() > 5


def test_bad_arguments_exit_with_a_message():
    proc = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "demo", "--episodes", "0"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "not a positive int" in proc.stderr


@pytest.mark.parametrize("argv", [["nope"], ["demo", "--episodes", "x"]])
def test_argparse_rejects(argv):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
