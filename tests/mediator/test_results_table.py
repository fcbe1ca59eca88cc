"""Merging evaluate reports over consecutive episode ranges (mediator/results_table.py)."""

from __future__ import annotations

import json

import pytest

from when2ask_manip.mediator.results_table import merge_reports


def _report(seeds: range, stage3: list[bool], **extra) -> dict:
    episodes = [{"seed": s, "spec_index": s % 100, "stage1": True, "stage2": True,
                 "stage3": hit, "interactions": 4, "steps": 100, "llm_wall_s": 0.0}
                for s, hit in zip(seeds, stage3, strict=True)]
    return {"method": "hardcoded", "split": "test", "seed": seeds[0], "episodes": episodes,
            "summary": {}, "skill_rules": "habitat",
            "planner": {"model": "m", "interactions": 4 * len(seeds), "cache_hits": 1}, **extra}


def test_merge_orders_episodes_recomputes_the_summary_and_sums_counts():
    merged = merge_reports([_report(range(2, 4), [False, True]),
                            _report(range(0, 2), [True, True])])
    assert [e["seed"] for e in merged["episodes"]] == [0, 1, 2, 3]
    assert merged["seed"] == 0 and merged["summary"]["stage3_success"]["mean"] == 0.75
    assert merged["planner"] == {"model": "m", "interactions": 16, "cache_hits": 2}
    assert merged["parts"] == [{"seed": 2, "episodes": 2}, {"seed": 0, "episodes": 2}]


def test_parts_run_on_other_engines_merge_and_keep_their_engines():
    old = _report(range(0, 2), [True, True], engine={"num_envs": 16, "workers": 2})
    new = _report(range(2, 4), [True, False], engine={"num_envs": 8, "groups": 2})
    merged = merge_reports([old, new])
    assert [p["engine"] for p in merged["parts"]] == [old["engine"], new["engine"]]


def test_a_part_written_before_a_setting_existed_merges_at_its_default():
    old = _report(range(0, 2), [True, True])  # before translator_noise was recorded
    merged = merge_reports([old, _report(range(2, 4), [True, False], translator_noise=0.0)])
    assert merged["translator_noise"] == 0.0 and len(merged["episodes"]) == 4
    with pytest.raises(ValueError, match="'translator_noise': 0.1 against 0.0"):
        merge_reports([old, _report(range(2, 4), [True, False], translator_noise=0.1)])


def test_parts_without_a_planner_merge():
    """Never's reports: planner None."""
    parts = [{**_report(r, [False, False]), "planner": None} for r in (range(0, 2), range(2, 4))]
    merged = merge_reports(parts)
    assert merged["planner"] is None and len(merged["episodes"]) == 4


@pytest.mark.parametrize("parts, message", [
    ([_report(range(0, 2), [True] * 2), _report(range(1, 3), [True] * 2)], "more than one"),
    ([_report(range(0, 2), [True] * 2), _report(range(3, 5), [True] * 2)], "[2] are missing"),
    ([_report(range(0, 2), [True] * 2), _report(range(2, 4), [True] * 2, skill_rules="gated")],
     "'skill_rules'"),
    ([_report(range(0, 2), [True] * 2),
      {**_report(range(2, 4), [True] * 2), "planner": {"model": "other", "interactions": 1}}],
     "'planner'"),
])
def test_merge_refuses_parts_that_are_not_one_run(parts, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        merge_reports(parts)


@pytest.mark.slow
def test_two_evaluations_merged_equal_one_over_both_ranges(tmp_path, monkeypatch):
    """The real evaluate (scripted actor, bundled planner): episodes 0-1 and 2-3 run apart and
    merged are the episodes of one run over 0-3."""
    from when2ask_manip.cli import main

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    runs = {}
    for name, seed, n in (("all", 0, 4), ("head", 0, 2), ("tail", 2, 2)):
        out = tmp_path / f"{name}.json"
        assert main(["evaluate", "--actor", "scripted", "--skill-rules", "gated",
                     "--method", "hardcoded", "--seed",
                     str(seed), "--episodes", str(n), "--json", str(out)]) == 0
        runs[name] = json.loads(out.read_text())
    merged = json.loads(json.dumps(merge_reports([runs["head"], runs["tail"]])))  # as saved

    def strip(e: dict) -> dict:  # wall times differ from run to run
        return {k: v for k, v in e.items() if not k.endswith("wall_s")}

    assert [strip(e) for e in merged["episodes"]] == [strip(e) for e in runs["all"]["episodes"]]
    assert merged["summary"]["stage3_success"] == runs["all"]["summary"]["stage3_success"]
