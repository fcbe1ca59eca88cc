"""Skill evaluation: seeded episodes, the report's fields, hand-off starts."""

from __future__ import annotations

import pytest

from skills.evaluate import evaluate_skill


def test_scripted_navigate_from_handoff_starts_is_reported():
    report = evaluate_skill("navigate", "scripted", 2, seed=3, depth_size=64,
                            nav_handoff_prob=1.0)
    assert report["nav_handoff_prob"] == 1.0 and report["n"] == 2
    assert report["success_rate"] == 1.0, report["episodes"]
    assert [e["seed"] for e in report["episodes"]] == [3, 4]


def test_bad_handoff_prob_is_named():
    with pytest.raises(ValueError, match="nav_handoff_prob=2.0"):
        evaluate_skill("navigate", "scripted", 1, nav_handoff_prob=2.0)
