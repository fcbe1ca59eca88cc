"""scripts/sweep.py: the grid's cells, its training cells (When2Ask per regime or room, lambda
and training seed) and, slow, a MiniGrid sweep that trains, evaluates, writes its tables and
resumes."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _sweep_module():
    spec = importlib.util.spec_from_file_location("sweep", ROOT / "scripts" / "sweep.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["sweep"] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def _args(**kw):
    """A SweepConfig, list settings given as their flags' comma-separated text."""
    sweep = _sweep_module()
    base = dict(out_dir="out", methods="hardcoded", episodes=10)
    listed = {"methods": str, "regimes": str, "rooms": str, "seeds": int, "penalties": float,
              "train_seeds": int}
    values = {k: tuple(listed[k](x) for x in v.split(",") if x) if k in listed else v
              for k, v in {**base, **kw}.items()}
    return sweep.SweepConfig(**values)


def test_a_grid_without_penalties_trains_nothing():
    sweep = _sweep_module()
    args = _args()
    assert sweep.training_cells(args) == []
    assert [c.run for c in sweep.grid_cells(args)] == ["habitat_hardcoded_s0"]


def test_each_lambda_and_training_seed_is_trained_once_then_evaluated_from_its_checkpoint():
    sweep = _sweep_module()
    args = _args(regimes="habitat,network", penalties="0.01,0.1", train_seeds="0,1",
                 train_args="--total-steps 64", episodes=4, chunk=2)
    trainings = sweep.training_cells(args)
    assert len(trainings) == 2 * 2 * 2
    first = trainings[0]
    assert first.name == "habitat_pen0.01_t0"
    assert first.out == str(Path("out/train/habitat_pen0.01_t0/training.json"))
    command = " ".join(first.command)
    assert "train-mediator --method when2ask --skill-rules habitat --penalty 0.01 --seed 0" \
        in command
    assert command.endswith("--resume --total-steps 64")  # a stopped training goes on
    cells = sweep.grid_cells(args)
    runs = sorted({c.run for c in cells})
    assert "network_when2ask-pen0.1-t1_s0" in runs and "habitat_hardcoded_s0" in runs
    assert len(runs) == 2 * (1 + 4)
    trained = [c for c in cells if c.run == "network_when2ask-pen0.1-t1_s0"]
    assert len(trained) == 2  # two chunks of two episodes
    assert all("--checkpoint " + str(Path("out/train/network_pen0.1_t1/asking_policy.pt"))
               in " ".join(c.command) for c in trained)


def test_minigrid_trainings_use_the_task_trainer():
    sweep = _sweep_module()
    (cell,) = sweep.training_cells(_args(rooms="key-in-box", penalties="0.05"))
    assert "train-task-mediator --task minigrid-key-in-box --penalty 0.05" in " ".join(
        cell.command)


def test_bad_penalties_are_refused_by_name():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "sweep.py"), "--out-dir",
                           "x", "--penalties", "0.1,high"], capture_output=True, text=True)
    assert proc.returncode == 2 and "--penalties" in proc.stderr and "high" in proc.stderr


@pytest.mark.slow
def test_a_minigrid_sweep_trains_evaluates_and_resumes(tmp_path):
    def run() -> dict:
        proc = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "sweep.py"), "--out-dir", str(tmp_path),
             "--rooms", "simple-door-key", "--methods", "hardcoded", "--penalties", "0.05,0.1",
             "--episodes", "3", "--train-args", "--total-steps 128 --num-envs 2 "
             "--ppo.n-steps 32 --ppo.batch-size 32 --checkpoint-every 64", "--json"],
            capture_output=True, text=True, env=dict(os.environ), timeout=1200)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        return json.loads(proc.stdout.strip().splitlines()[-1])

    summary = run()
    assert summary["trainings"] == 2 and summary["cells"] == 3
    for pen in ("0.05", "0.1"):
        training = json.loads((tmp_path / f"train/minigrid-simple-door-key_pen{pen}_t0"
                               / "training.json").read_text())
        assert training["steps"] >= 128
        report = json.loads((tmp_path / f"runs/minigrid-simple-door-key_when2ask-pen{pen}-t0"
                             "_s0.json").read_text())
        assert report["checkpoint"].endswith(f"pen{pen}_t0/asking_policy.pt")
        assert len(report["episodes"]) == 3
        table = (tmp_path / f"table_pen{pen}.md").read_text()
        assert "| simple-door-key | hardcoded | 1 x 3 |" in table
        assert "| simple-door-key | when2ask | 1 x 3 |" in table
    # Resuming: nothing finished runs again.
    policy = tmp_path / "train/minigrid-simple-door-key_pen0.05_t0/asking_policy.pt"
    mtime = policy.stat().st_mtime_ns
    run()
    assert policy.stat().st_mtime_ns == mtime
