"""The hand-off matrix from hand-made chain records and skill reports (known rates)."""

from __future__ import annotations

import pytest

from when2ask_manip.mediator.tasks.pickplace.handoff import (
    chain_handoffs,
    handoff_matrix,
    matrix_markdown,
    own_start_rates,
)

ORDER = ["Navigate(table)", "Pick(apple)", "Navigate(sink)", "Place(apple, sink)"]


def _record(seed: int, successes: list[bool]) -> dict:
    """An episode whose options ran in order, one per entry of `successes`."""
    return {"seed": seed, "options": [{"option": o, "steps": 5, "end": "done", "success": ok}
                                      for o, ok in zip(ORDER, successes, strict=False)]}


RECORDS = [
    _record(0, [True, True, True, True]),
    _record(1, [False, True, True, False]),  # Pick got through after a failed Navigate
    _record(2, [True, False]),  # Pick timed out: the episode ended
    _record(3, [False, False]),
]


def test_chain_rates_count_starts_and_successful_predecessors():
    m = chain_handoffs(RECORDS)
    assert m["Navigate(table)"]["started"]["n"] == 4
    assert m["Navigate(table)"]["started"]["success"] == 2
    assert (m["Pick(apple)"]["started"]["n"], m["Pick(apple)"]["started"]["success"]) == (4, 2)
    after = m["Pick(apple)"]["after_success"]  # episodes 0 and 2
    assert (after["n"], after["success"], after["rate"]) == (2, 1, 0.5)
    assert m["Navigate(sink)"]["started"]["n"] == 2
    assert m["Place(apple, sink)"]["after_success"] == {
        "n": 2, "success": 1, "rate": 0.5, "ci95": pytest.approx([0.0945, 0.9055], abs=1e-3)}


def test_own_start_splits_navigate_by_option_and_the_matrix_renders():
    reports = {
        "navigate": {"episodes": [{"option": "Navigate(table)", "success": True},
                                  {"option": "Navigate(sink)", "success": False},
                                  {"option": "Navigate(sink)", "success": True}]},
        "pick": {"episodes": [{"option": "Pick(apple)", "success": True}]},
        "place": {"episodes": [{"option": "Place(apple, sink)", "success": False}]},
    }
    own = own_start_rates(reports)
    assert [own[o]["n"] for o in ORDER] == [1, 1, 2, 1]
    assert own["Navigate(sink)"]["rate"] == 0.5
    table = matrix_markdown({"learned": handoff_matrix(RECORDS, reports)})
    assert "| Pick(apple) | 100.0 % [21, 100] (1) | 50.0 % [15, 85] (4) |" in table


def test_a_record_out_of_the_fixed_order_is_named():
    bad = {"seed": 9, "options": [{"option": "Pick(apple)", "success": True}]}
    with pytest.raises(ValueError, match="seed=9 ran 'Pick\\(apple\\)' as option 0"):
        chain_handoffs([bad])


def test_a_skill_without_a_report_has_no_own_start_episodes():
    own = own_start_rates({"pick": {"episodes": [{"option": "Pick(apple)", "success": True}]}})
    assert own["Pick(apple)"]["n"] == 1 and own["Place(apple, sink)"]["n"] == 0
    assert "– (0)" in matrix_markdown({"learned": handoff_matrix(RECORDS, {})})
