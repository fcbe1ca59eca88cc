"""Fact vocabulary, ground truth, and free-text parsing."""

from __future__ import annotations

import pytest

from when2ask_manip.options import Option
from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.evaluate import eval_queries
from when2ask_manip.planner.parsing import parse_option


def test_every_option_is_the_answer_somewhere_and_rules_hold():
    situations = V.consistent_situations()
    assert {s.answer for s in situations} == set(Option)
    assert V.correct_option([V.HOLDING, V.NEAR_SINK]) is Option.PLACE
    assert V.correct_option([V.HOLDING, V.NEAR_TABLE]) is Option.NAVIGATE_SINK
    assert V.correct_option([V.APPLE_IN_REACH, V.NOT_HOLDING]) is Option.PICK
    assert V.correct_option([V.APPLE_VISIBLE, V.NOT_HOLDING, V.NEAR_TABLE]) is \
        Option.NAVIGATE_TABLE
    for s in situations:  # holding is always stated, one way or the other
        assert (V.HOLDING in s.facts) != (V.NOT_HOLDING in s.facts)


def test_eval_queries_use_both_phrasings_without_duplicates():
    queries = eval_queries()
    assert len({tuple(f) for f, _, _ in queries}) == len(queries)
    assert {p for _, _, p in queries} == {"train", "heldout"}


def test_fresh_phrasing_only_on_request_and_bad_names_are_named():
    fresh = eval_queries(("fresh",))
    assert {p for _, _, p in fresh} == {"fresh"}
    assert len(fresh) == len(eval_queries()) // 2  # one wording instead of two
    with pytest.raises(ValueError, match="'casual'.*allowed are"):
        eval_queries(("train", "casual"))


@pytest.mark.parametrize("phrasing", ["heldout", "fresh"])
def test_no_evaluation_wording_is_used_in_fine_tuning(phrasing):
    held = set(V.PHRASINGS[phrasing].values())
    augment = {p for phrases in V.AUGMENT_PHRASINGS.values() for p in phrases}
    assert set(V.AUGMENT_PHRASINGS) == set(V.FACTS)
    assert set(V.PHRASINGS[phrasing]) == set(V.FACTS)
    assert not held & augment
    assert not held & set(V.FACTS)
    others = {p for name, table in V.PHRASINGS.items() if name != phrasing
              for p in table.values()}
    assert not held & others


def test_strict_and_lenient_fact_checking():
    with pytest.raises(ValueError, match="unknown fact.*'robot is dancing'"):
        V.validate_facts(["robot is dancing"])
    assert V.validate_facts(["robot is dancing"], strict=False) == ["robot is dancing"]
    assert V.validate_facts(["the robot's gripper is empty"]) == ["the robot's gripper is empty"]
    with pytest.raises(ValueError, match="list of strings"):
        V.validate_facts("apple is visible")


@pytest.mark.parametrize("reply, expected", [
    ("Navigate(sink)", Option.NAVIGATE_SINK),
    ("  pick(APPLE).", Option.PICK),
    ("Next skill: Place(apple, sink)", Option.PLACE),
    ("Navigate (table)", Option.NAVIGATE_TABLE),
    ("The robot should go to the sink now.", Option.NAVIGATE_SINK),
    ("move to the table", Option.NAVIGATE_TABLE),
    ("grab the apple", Option.PICK),
    ("put it in the basin", Option.PLACE),
    ("place_apple_in_sink", Option.PLACE),
    ("", None),
    ("   ", None),
    ("I am not sure.", None),
    ("navigate", None),  # a navigation with no target names no option
])
def test_parse_option(reply, expected):
    assert parse_option(reply) is expected
