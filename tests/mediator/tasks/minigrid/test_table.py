"""MiniGrid's Table 1 best-of row from hand-made reports (known answers)."""

from __future__ import annotations

import pytest

from when2ask_manip.mediator.tasks.minigrid.table import grid_table


def _report(method: str, seed: int, solved: list[bool], episode_seeds=None) -> dict:
    seeds = episode_seeds or range(10000, 10000 + len(solved))
    return {"task": "minigrid-key-in-box", "method": method, "seed": seed,
            "episodes": [{"seed": s, "success": ok, "interactions": 1, "steps": 10}
                         for s, ok in zip(seeds, solved, strict=True)]}


def test_best_of_is_per_training_seed_and_a_single_run_stands_for_every_seed():
    reports = [_report("hardcoded", 0, [True, False, False]),
               _report("hardcoded", 1, [True, False, False]),
               _report("random", 0, [False, True, False]),
               _report("random", 1, [False, False, False]),
               _report("onchange", 0, [False, False, True])]  # run once: every seed's
    row = [line for line in grid_table(reports).splitlines() if "best-of" in line][0]
    # seed 0: all three solved; seed 1: episodes 0 and 2 -> 5 of 6, per seed 100 % and 67 %
    assert "| 2 x 3 | 83.3% [" in row and "| 67%-100% |" in row


def test_best_of_needs_the_same_episodes():
    reports = [_report("hardcoded", 0, [True, False]),
               _report("always", 0, [True, True], episode_seeds=[5, 6])]
    with pytest.raises(ValueError, match="ran different episodes"):
        grid_table(reports)
    assert "best-of" not in grid_table([_report("hardcoded", 0, [True])])  # one baseline
