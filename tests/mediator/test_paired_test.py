"""McNemar's exact test on hand-made records with known p-values."""

from __future__ import annotations

import pytest

from when2ask_manip.mediator.paired_test import mcnemar_exact, paired_test


@pytest.mark.parametrize("only_a,only_b,p", [
    (0, 0, 1.0), (3, 3, 1.0), (0, 5, 0.0625), (5, 0, 0.0625),
    (1, 9, 22 / 1024),  # 2 * (C(10,0) + C(10,1)) / 2^10
    (0, 6, 2 / 64), (2, 8, 2 * (1 + 10 + 45) / 1024),
])
def test_known_p_values(only_a, only_b, p):
    assert mcnemar_exact(only_a, only_b) == pytest.approx(p)


def _records(flags):
    return [{"seed": k, "spec_index": k % 100, "stage3": f} for k, f in enumerate(flags)]


def test_paired_records_count_only_discordant_episodes():
    a = _records([1, 1, 0, 0, 1, 0, 0, 0])
    b = _records([1, 0, 1, 1, 1, 1, 1, 1])
    out = paired_test(a, b)
    assert (out["only_a"], out["only_b"], out["episodes"]) == (1, 5, 8)
    assert out["p_value"] == pytest.approx(2 * (1 + 6) / 64)


def test_unpaired_records_are_refused():
    with pytest.raises(ValueError, match="same episodes"):
        paired_test(_records([1]), _records([1, 0]))
    shifted = [{**r, "seed": r["seed"] + 1} for r in _records([1, 0])]
    with pytest.raises(ValueError, match="is paired with"):
        paired_test(_records([1, 0]), shifted)
    with pytest.raises(ValueError, match="only_a=-1"):
        mcnemar_exact(-1, 2)


def test_table_reports_each_methods_p_value_against_hardcoded():
    from when2ask_manip.mediator.results_table import results_table

    def report(method, flags):
        eps = [{**r, "stage1": r["stage3"], "stage2": r["stage3"], "interactions": 4,
                "steps": 100, "llm_wall_s": 0.0} for r in _records(flags)]
        n = len(eps)
        rate = {"mean": sum(flags) / n, "ci95": (0.0, 1.0)}
        return {"method": method, "episodes": eps,
                "summary": {"stage1_success": rate, "stage2_success": rate,
                            "stage3_success": rate, "interactions": {"mean": 4.0},
                            "steps": {"mean": 100.0}, "llm_wall_s": {"mean": 0.0}}}

    md, csv_text = results_table([report("hardcoded", [0] * 6), report("when2ask", [1] * 6)])
    assert "Stage3 p vs hardcoded" in md
    assert "| 0.0312 (6 vs 0) |" in md and md.count("| - |") == 1  # 2 / 64
    assert "95 % Wilson intervals" in md and "McNemar's exact test" in md
    import csv
    rows = list(csv.DictReader(csv_text.splitlines()))
    assert rows[1]["method"] == "when2ask" and float(rows[1]["stage3"]) == 1.0
    assert float(rows[1]["stage3_p_vs_hardcoded"]) == 0.03125
    assert (rows[1]["stage3_only_this_vs_hardcoded"],
            rows[1]["stage3_only_hardcoded"]) == ("6", "0")
    assert rows[0]["stage3_p_vs_hardcoded"] == "" and float(rows[0]["stage3_ci95_high"]) == 1.0


def test_rows_of_one_method_are_told_apart_by_their_checkpoint():
    from when2ask_manip.mediator.results_table import row_labels

    reports = [{"method": "hardcoded"},
               {"method": "when2ask", "checkpoint": "runs/seed1/asking_policy.pt"},
               {"method": "when2ask", "checkpoint": "runs/seed2/asking_policy.pt"},
               {"method": "when2ask"}]
    assert row_labels(reports) == ["hardcoded", "when2ask (seed1)", "when2ask (seed2)",
                                   "when2ask (#4)"]


def _report(method, stages, interactions=4):
    from when2ask_manip.mediator.evaluate import summarize_episodes

    eps = [{"seed": k, "spec_index": k, "stage1": s >= 1, "stage2": s >= 2, "stage3": s >= 3,
            "interactions": interactions, "steps": 100, "llm_wall_s": 0.0}
           for k, s in enumerate(stages)]
    return {"method": method, "episodes": eps, "summary": summarize_episodes(eps),
            "skill_rules": "network"}


def test_best_of_counts_an_episode_any_baseline_solved_per_stage():
    from when2ask_manip.mediator.results_table import best_of, results_table

    hc, oc = _report("hardcoded", [3, 0, 1, 0]), _report("onchange", [0, 3, 2, 0])
    row = best_of([hc, oc, _report("when2ask", [3, 3, 3, 3])])  # a learned method is no part
    assert row["of"] == ["hardcoded", "onchange"]
    assert [e["stage3"] for e in row["episodes"]] == [True, True, False, False]
    assert [e["stage2"] for e in row["episodes"]] == [True, True, True, False]
    assert best_of([hc]) is None  # one baseline: no union to take
    md, _ = results_table([hc, oc])
    assert "| best-of | 4 |" in md and "headroom row" in md and "Skill regime: network" in md
    assert "Stage3 p vs onchange" in md  # OnChange is a reference beside Hard-coded


def test_p_values_pair_only_the_episodes_both_ran():
    """An oracle run of the first 3 episodes beside a 4-episode Hard-coded run: the paired
    test uses the 3 shared episodes and says so."""
    from when2ask_manip.mediator.results_table import results_table

    md, _ = results_table([_report("hardcoded", [0, 0, 0, 3]), _report("oracle", [3, 3, 3])])
    assert "(3 vs 0, 3 shared)" in md


def test_a_row_without_any_stage1_says_so_instead_of_rating_it():
    from when2ask_manip.mediator.results_table import results_table

    md, _ = results_table([_report("hardcoded", [3, 1, 0]), _report("never", [0, 0, 0])])
    never = next(line for line in md.splitlines() if line.startswith("| never |"))
    assert "no episode reached Stage1 (of 3; upper 95 % bound" in never
    assert "0.0 %" not in never
    hardcoded = next(line for line in md.splitlines() if line.startswith("| hardcoded |"))
    assert "66.7 %" in hardcoded  # a row with Stage1 episodes is rated as before


def test_a_gzipped_report_loads_as_its_json_and_a_broken_one_is_named(tmp_path):
    import gzip
    import json

    from when2ask_manip.mediator.results_table import load_report

    report = _report("hardcoded", [3, 1, 0])
    plain, packed, broken = (tmp_path / n for n in ("r.json", "r.json.gz", "b.json.gz"))
    plain.write_text(json.dumps(report))
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    broken.write_bytes(b"not gzip")
    assert load_report(packed) == load_report(plain)
    with pytest.raises(ValueError, match=r"b\.json\.gz is not JSON"):
        load_report(broken)


def test_a_method_run_several_times_gets_a_row_with_its_mean_range_and_largest_p():
    from when2ask_manip.mediator.results_table import results_table

    hc = _report("hardcoded", [0, 0, 0, 0])
    seeds = [{**_report("when2ask", stages), "checkpoint": f"runs/t{k}/asking_policy.pt"}
             for k, stages in enumerate(([3, 3, 0, 0], [3, 3, 3, 3]))]
    md, _ = results_table([hc, *seeds])
    row = next(line for line in md.splitlines() if line.startswith("| when2ask: 2 runs |"))
    # Stage3 50 % and 100 %: mean 75, range 50-100; p 0.5 (2 vs 0) and 0.125 (4 vs 0)
    assert "| 75.0 (50.0-100.0) % |" in row and "| largest 0.5 |" in row
    assert "| when2ask (t0) |" in md and "| when2ask (t1) |" in md
    assert "the largest of its runs' p" in md
