"""scripts/render_handoff.py from two reports: the episode both replayed, paired by seed (the
reports may cover different episode ranges), filmed from the records' env actions."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv

ROOT = Path(__file__).resolve().parents[2]


def test_two_reports_replay_into_one_video(tmp_path):
    config = MediatorConfig(split="test", depth_size=32, max_episode_steps=200,
                            ask_on_termination=True, replay_seeds=(3,))
    venv = VecMediatorEnv(rule_planner, config, engine=EngineConfig(num_envs=2, workers=0))
    try:  # the left covers episodes 3-4, the right 2-3: seed 3 is in both, at other places
        left = evaluate(venv, HardCodedMediator(), 2, 3, progress=False)
        right = evaluate(venv, AlwaysMediator(), 2, 2, progress=False)
    finally:
        venv.close()
    (tmp_path / "left.json").write_text(json.dumps(left))
    (tmp_path / "right.json.gz").write_bytes(gzip.compress(json.dumps(right).encode()))
    out = tmp_path / "v.mp4"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_handoff.py"),
                           "--left-report", str(tmp_path / "left.json"),
                           "--right-report", str(tmp_path / "right.json.gz"),
                           "--stride", "50", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(out.with_suffix(".json").read_text())
    assert info["seed"] == 3 and info["methods"] == ["hardcoded", "always"]
    assert info["left"]["interactions"] == len(info["left"]["ask_labels"])
    assert "replay" not in info["left"] and "replay" not in info["right"]
    frames = iio.imread(out, index=None)
    assert frames.shape[0] >= 200 // 50 and frames.shape[2] > frames.shape[1]  # side by side
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_handoff.py"),
                          "--left-report", str(tmp_path / "left.json"),
                          "--right-report", str(tmp_path / "right.json.gz"), "--seed", "4",
                          "--out", str(tmp_path / "w.mp4")], capture_output=True, text=True,
                         timeout=600)
    assert bad.returncode != 0 and "--replay-seeds" in bad.stderr
