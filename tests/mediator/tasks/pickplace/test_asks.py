"""Where a policy asks: the per-episode ask counts by option step and goal distance, their
sum over episodes, and the analysis script's outputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator
from when2ask_manip.mediator.evaluate import run_episode, summarize_episodes
from when2ask_manip.mediator.tasks.pickplace.asks import (
    DIST_BINS,
    STEP_BIN,
    AskHistogram,
    ask_rates,
)
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.rules import fixed_order_plan
from when2ask_manip.options import Option

ROOT = Path(__file__).resolve().parents[4]


def test_counts_and_rates_on_hand_made_steps():
    a, b = AskHistogram(), AskHistogram()
    for step in range(40):  # 2 bins of 20 steps; asks at every 4th step, 0.9 m from the goal
        a.add(Option.PICK, step, 0.95, asked=step % 4 == 0)
    b.add(Option.PICK, 5, 99.0, asked=True)  # beyond the last distance bin: counted there
    rates = ask_rates([{"ask_hist": a.counts}, {"ask_hist": b.counts}, {}])["Pick(apple)"]
    assert rates["step_n"][:2].tolist() == [21, 20] and rates["step"][1] == 5 / 20
    assert rates["step"][0] == 6 / 21
    assert rates["dist_n"][9] == 40 and rates["dist"][9] == 10 / 40
    assert rates["dist_n"][DIST_BINS - 1] == 1 and rates["dist"][DIST_BINS - 1] == 1.0
    assert np.isnan(rates["step"][2])  # no step fell there


def test_real_episodes_count_every_decision_under_an_option(tmp_path):
    env = MediatorEnv(fixed_order_plan, MediatorConfig(depth_size=32, split="test"))
    try:
        hard = run_episode(env, HardCodedMediator(), seed=2, spec_index=2)
        always = run_episode(env, AlwaysMediator(), seed=2, spec_index=2)
    finally:
        env.close()
    for record in (hard, always):
        counts = record["ask_hist"]
        decisions = sum(sum(c["step_n"]) for c in counts.values())
        asks = sum(sum(c["step_asks"]) for c in counts.values())
        # Every step but the first (no option yet) is decided under a running option.
        assert decisions == record["steps"] - 1
        assert asks == record["interactions"] - 1
        assert all(sum(c["dist_n"]) == sum(c["step_n"]) for c in counts.values())
    # Always asks at every step; Hard-coded only at an option's end, once per later option.
    assert all(r == 1.0 for c in ask_rates([always]).values() for r in c["step"]
               if not np.isnan(r))
    assert hard["stage3"] and hard["interactions"] == 4
    nav = ask_rates([hard])["Navigate(table)"]
    assert nav["step_n"].sum() > STEP_BIN and np.nansum(nav["step"] * nav["step_n"]) == 1
    reports = []
    for method, record in (("hardcoded", hard), ("always", always)):
        path = tmp_path / f"{method}.json"
        path.write_text(json.dumps({"method": method, "episodes": [record],
                                    "summary": summarize_episodes([record])}))
        reports.append(str(path))
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "ask_analysis.py"), *reports,
                          "--png", str(tmp_path / "asks.png")],
                         capture_output=True, text=True, check=True).stdout
    assert "| end | hardcoded | always |" in out
    want = "| success | 1 | 1 |" if always["end"] == "success" else f"| {always['end']} | 0 | 1 |"
    assert want in out
    assert (tmp_path / "asks.png").read_bytes()[:4] == b"\x89PNG"
