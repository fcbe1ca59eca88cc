"""`when2ask-manip evaluate` with the real bundled planner, and `table`."""

from __future__ import annotations

import json

from when2ask_manip.cli import main


def test_evaluate_writes_valid_json_and_table(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    out = tmp_path / "hardcoded.json"
    assert main(["evaluate", "--method", "hardcoded", "--episodes", "2", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert len(report["episodes"]) == 2
    summary = report["summary"]
    for k in ("stage1_success", "stage2_success", "stage3_success"):
        lo, hi = summary[k]["ci95"]
        assert 0.0 <= lo <= summary[k]["mean"] <= hi <= 1.0
    assert summary["interactions"]["mean"] >= 1 and summary["steps"]["mean"] > 0
    assert all({"stage3", "interactions", "steps", "llm_wall_s", "end"} <= set(e)
               for e in report["episodes"])
    capsys.readouterr()
    assert main(["table", str(out), "--csv", str(tmp_path / "t.csv")]) == 0
    table = capsys.readouterr().out
    assert "| hardcoded | 2 |" in table and (tmp_path / "t.csv").read_text().count("\n") == 2


def test_evaluate_rejects_missing_checkpoint(tmp_path, capsys):
    code = main(["evaluate", "--method", "when2ask", "--episodes", "1",
                 "--checkpoint", str(tmp_path / "nope.pt")])
    assert code == 2 and "nope.pt" in capsys.readouterr().err


def test_mediator_env_passes_gymnasium_check_env_with_the_real_planner(monkeypatch):
    """info["plan"] repeats for the same seed and actions; what the answer cost (latency,
    cache hit) is kept apart, on last_plan_cost."""
    from gymnasium.utils.env_checker import check_env

    from when2ask_manip.mediator.protocol import ASK
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
    from when2ask_manip.planner import Planner, PlannerConfig

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    env = MediatorEnv(Planner(PlannerConfig()).plan, MediatorConfig(depth_size=32))
    try:
        check_env(env, skip_render_check=True)
        env.reset(seed=0)
        _, _, _, _, info = env.step(ASK)
        assert info["plan"]["option"] == "Navigate(table)" and "latency_s" not in info["plan"]
        assert env.last_plan_cost["latency_s"] > 0 and "cache_hit" in env.last_plan_cost
        env.step(0)
        assert env.last_plan_cost is None
    finally:
        env.close()
