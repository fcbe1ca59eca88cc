"""The when2ask-manip CLI: the demo job end to end, and bad arguments."""

from __future__ import annotations

import json
import subprocess
import sys

import imageio.v3 as iio
import pytest

from when2ask_manip.cli import main


def test_demo_compares_methods_and_writes_table_and_video(tmp_path, capsys):
    out = tmp_path / "demo"
    argv = ["demo", "--episodes", "1", "--methods", "hardcoded,when2ask", "--actor", "scripted",
            "--out-dir", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| hardcoded |" in printed and "| when2ask |" in printed and "Stage3" in printed
    for method in ("hardcoded", "when2ask"):
        report = json.loads((out / f"{method}.json").read_text())
        assert len(report["episodes"]) == 1 and report["actor"] == "scripted"
        assert report["summary"]["interactions"]["mean"] == report["episodes"][0]["interactions"]
    assert (out / "table.csv").read_text().startswith("method,episodes,Stage1")
    summary = json.loads((out / "results.json").read_text())
    frames = iio.imread(summary["video"]["path"], index=None)
    assert frames.shape[-1] == 3 and frames.shape[2] == 2 * 640  # two episodes side by side
    steps = max(json.loads((out / f"{m}.json").read_text())["episodes"][0]["steps"]
                for m in ("hardcoded", "when2ask"))
    assert frames.shape[0] >= steps // 2  # every 2nd env step, Reset Arm steps included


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
