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


def test_the_p_column_is_the_largest_mcnemar_p_over_a_methods_runs():
    from when2ask_manip.mediator.paired_test import mcnemar_exact

    n = 12
    hard = _report("hardcoded", 0, [False] * n)
    onchange = _report("onchange", 0, [True] * n)
    runs = [_report("when2ask", 0, [True] * n),  # 12 discordant pairs against Hard-coded
            _report("when2ask", 0, [True] * 9 + [False] * 3)]  # 9 against it, 3 vs OnChange
    rows = {line.split(" | ")[1]: line for line in grid_table([hard, onchange, *runs])
            .splitlines() if line.startswith("| key-in-box")}
    p_hard, p_onchange = rows["when2ask"].rstrip(" |").rsplit(" | ", 1)[1].split(" / ")
    assert p_hard == f"{mcnemar_exact(9, 0):.2g}"  # the larger of 2^-11 and 2^-8
    assert p_onchange == "1"  # the first run ties OnChange (p 1), the second 0 / 3 (0.25)
    assert rows["hardcoded"].rstrip(" |").rsplit(" | ", 1)[1].startswith("- / ")
    assert rows["onchange"].rstrip(" |").rsplit(" | ", 1)[1].endswith(" / -")
