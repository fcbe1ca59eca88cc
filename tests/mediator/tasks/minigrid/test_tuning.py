"""The planner adapter's observations: collected by Always on the room's mediator env."""

from __future__ import annotations

from when2ask_manip.mediator.tasks.minigrid.translator import FACT_VOCABULARY, expert_plan
from when2ask_manip.mediator.tasks.minigrid.tuning import collect_observations
from when2ask_manip.minigrid.rooms import TEST_SEEDS


def test_collected_observations_are_distinct_known_and_repeatable():
    first = collect_observations("key-in-box", TEST_SEEDS[:10], explore_p=0.2)
    assert first == collect_observations("key-in-box", TEST_SEEDS[:10], explore_p=0.2)
    assert len({tuple(f) for f in first}) == len(first)
    assert all(set(f) <= set(FACT_VOCABULARY) for f in first)
    assert all(expert_plan(f) for f in first)


def test_the_same_observations_as_the_loop_the_engine_replaced():
    # The hand-written episode loop that collect_observations replaced met these many distinct
    # fact lists on KeyInBox's 100 test seeds without exploring (measured 2026-12-24, before
    # the change; the other rooms and the 300 training seeds agreed list for list too).
    assert len(collect_observations("key-in-box", TEST_SEEDS, explore_p=0.0)) == 63
