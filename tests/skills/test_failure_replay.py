"""Pick's grip gate on the real scene, and the failure replay of scripts/pick_failures.py."""

from __future__ import annotations

import gzip
import json
import subprocess
import sys
from pathlib import Path

import pytest

from when2ask_manip.skills.actor import shipped_skill_checkpoint
from when2ask_manip.skills.evaluate import evaluate_skill

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "pick_failures.py"
# Test episode seed 84 (spec 84): the shipped Pick's network brings the grip site onto the apple
# and keeps its grip output open there, so the fingers push the apple off the table.
PUSHED_OFF = 84


@pytest.fixture(scope="module")
def reports():
    return {gate: evaluate_skill("pick", shipped_skill_checkpoint("pick"), 1, seed=PUSHED_OFF,
                                 num_envs=1, workers=0, pick_grip_gate=gate)
            for gate in ("none", "auto")}


def test_the_auto_grip_gate_grasps_the_apple_the_network_pushes_away(reports):
    none, auto = reports["none"]["episodes"][0], reports["auto"]["episodes"][0]
    assert reports["none"]["pick_grip_gate"] == "none" and not none["success"]
    assert not none["timeout"]  # ended early: the apple on the floor
    assert reports["auto"]["pick_grip_gate"] == "auto" and auto["success"]


def _run(tmp_path: Path, report: dict) -> subprocess.CompletedProcess:
    path = tmp_path / "report.json.gz"
    with gzip.open(path, "wt") as f:
        json.dump(report, f)
    return subprocess.run([sys.executable, str(SCRIPT), "--checkpoint",
                           str(shipped_skill_checkpoint("pick")), "--report", str(path),
                           "--out", str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=600)


def test_the_replay_finds_the_apple_in_reach_with_the_grip_open(reports, tmp_path):
    proc = _run(tmp_path, reports["none"])
    assert proc.returncode == 0, proc.stderr
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["pick_grip_gate"] == "none"  # replayed as the report ran
    assert out["failures"] == {"on the floor, never held": 1}
    (episode,) = out["episodes"]
    assert episode["seed"] == PUSHED_OFF and episode["steps"] == reports["none"]["episodes"][0][
        "steps"]
    assert episode["steps_in_grasp_reach_not_held"] > 0 and episode["max_grip_output_in_reach"] < 0


def test_a_report_of_another_skill_is_refused_by_name(reports, tmp_path):
    proc = _run(tmp_path, {**reports["none"], "skill": "place"})
    assert proc.returncode == 2
    assert "a pick test report is needed, got 'place'" in proc.stderr


def test_a_replay_resets_on_the_reports_spec_only_where_the_report_ran_the_schedule(reports):
    from when2ask_manip.skills.failure_replay import replay_options

    episode = reports["none"]["episodes"][0]
    assert reports["none"]["schedule"] == "episode_schedule"
    assert replay_options(reports["none"], episode) == {"spec_index": PUSHED_OFF}
    old = {k: v for k, v in reports["none"].items() if k != "schedule"}  # before the schedule
    assert replay_options(old, episode) is None  # its spec was the env's draw: seed alone
