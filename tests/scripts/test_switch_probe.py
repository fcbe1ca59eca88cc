"""scripts/switch_probe.py's oracle mode: its probe finds a rule where there is one and none
where the labels are noise (synthetic candidates; the real data is an oracle report)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def _probe_module():
    spec = importlib.util.spec_from_file_location("switch_probe",
                                                  ROOT / "scripts" / "switch_probe.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["switch_probe"] = module
    spec.loader.exec_module(module)
    return module


def _report(label, episodes=30, per_episode=3, seed=0) -> dict:
    rng = np.random.default_rng(seed)
    names = ("apple_dist", "apple_bearing", "goal_dist", "goal_bearing", "is_holding",
             "ee_rest_dx", "ee_rest_dy", "ee_rest_dz")
    out = []
    for e in range(episodes):
        cands = []
        for k in range(per_episode):
            sensors = {n: float(rng.normal()) for n in names}
            sensors["apple_dist"] = float(rng.uniform(1.0, 3.0))
            won = label(sensors, rng)
            cands.append({"step": 10 * k, "option": "Navigate(table)", "answer": "Pick(apple)",
                          "option_steps": 10 * k, "facts": ["apple is within reach"],
                          "sensors": sensors, "switch_stage": 3 if won else 0,
                          "keep_stage": 1})
        cands.append({**cands[0], "switch_stage": 1})  # a tie: left out of the rows
        out.append({"seed": e, "oracle_candidates": cands})
    return {"episodes": out}


def test_the_probe_finds_a_rule_in_the_inputs():
    out = _probe_module().oracle_probe(_report(lambda s, rng: s["apple_dist"] < 1.8))
    assert out["tie"] == 30 and out["rows"] == 90
    assert out["threshold_leave_one_episode_out"] > 0.9
    assert out["threshold_feature"] == "apple_dist"
    assert out["logistic_leave_one_episode_out"] > out["majority"] + 0.1


def test_the_probe_finds_nothing_in_noise():
    out = _probe_module().oracle_probe(_report(lambda s, rng: bool(rng.random() < 0.5)))
    assert out["logistic_leave_one_episode_out"] < out["majority"] + 0.1


def test_a_report_without_candidates_is_refused():
    with pytest.raises(ValueError, match="no oracle_candidates"):
        _probe_module().oracle_probe({"episodes": [{"seed": 0}]})
