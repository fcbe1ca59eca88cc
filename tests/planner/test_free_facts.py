"""The free-form fact readers (Pick&Place and MiniGrid), and the planner reading free text for
real: the bundled LLM, through `--lenient`, on every consistent situation with its negations."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from when2ask_manip.mediator.tasks.minigrid.free_facts import read_free_grid_facts
from when2ask_manip.options import Option
from when2ask_manip.planner import Planner, PlannerConfig
from when2ask_manip.planner import vocabulary as V
from when2ask_manip.planner.free_facts import read_free_facts
from when2ask_manip.planner.free_phrasings import NEGATED, POSITIVE, TEMPLATES, free_queries

# The sentences the reader was written against (free_phrasings.py's sets are disjoint).
DEV = [
    (["robot is holding the apple", "robot is not near the sink"], (V.HOLDING,)),
    (["the robot has arrived at the table", "the apple is close enough to grasp",
      "the gripper is open and empty"], (V.APPLE_IN_REACH, V.NOT_HOLDING, V.NEAR_TABLE)),
    (["the robot is empty-handed", "table is close"], (V.NOT_HOLDING, V.NEAR_TABLE)),
    (["the apple is already in the sink", "the robot has arrived at the sink"],
     (V.NOT_HOLDING, V.NEAR_SINK, V.APPLE_IN_SINK)),
    (["the robot holds the apple and is near the sink", "the kitchen light is on"],
     (V.HOLDING, V.NEAR_SINK)),
    (["the robot can't reach the apple", "no apple in view", "the hand is free"],
     (V.NOT_HOLDING,)),
    (["the robot is far away from the table", "the robot is not far from the sink",
      "robot holds the apple"], (V.HOLDING, V.NEAR_SINK)),
    (["the robot has nothing in its grip", "the apple appears in the robot's view",
      "the apple is red"], (V.APPLE_VISIBLE, V.NOT_HOLDING)),
]


@pytest.mark.parametrize("facts, read", DEV)
def test_reader_maps_paraphrases_and_negations(facts, read):
    assert read_free_facts(facts).facts == read


def test_reader_reads_the_vocabulary_as_itself_and_drops_off_task_facts():
    for s in V.consistent_situations():
        assert read_free_facts(list(s.facts)).facts == s.facts
    out = read_free_facts([V.HOLDING, "the kitchen light is on", "the apple is red"])
    assert out.facts == (V.HOLDING,)
    assert out.ignored == ("the kitchen light is on", "the apple is red")


@pytest.mark.parametrize("facts, message", [
    (["robot holds the apple", "the hand is empty"], "contradict"),
    (["the apple is near the sink"], "cannot read the fact 'the apple is near the sink'"),
    ("apple is visible", "list of strings"),
])
def test_reader_refuses_what_it_cannot_read_by_name(facts, message):
    with pytest.raises(ValueError, match=message):
        read_free_facts(facts)


def test_every_free_form_list_reads_to_its_situations_answer():
    """Every set: 320 lists each; none read to a wrong plan, none refused (the figures of the
    sets' first runs, before the reader was mended on them, are in docs/free_facts.md)."""
    for templates in TEMPLATES:
        queries = free_queries(templates=templates)
        assert len(queries) == 320
        wrong = [(f, a) for f, a in queries
                 if V.correct_option(read_free_facts(f).facts) is not a]
        assert not wrong, wrong[:3]


def test_free_sets_share_no_sentence_with_the_dev_sentences_or_each_other():
    dev = {f for facts, _ in DEV for f in facts}
    sets = [{p for table in TEMPLATES[t][:2] for ps in table.values() for p in ps}
            for t in TEMPLATES]
    for i, words in enumerate(sets):
        assert not dev & words
        assert not any(words & other for other in sets[i + 1:])
    assert set(POSITIVE) == set(V.FACTS) and set(NEGATED) == set(V.FACTS) - {V.NOT_HOLDING}


@pytest.mark.parametrize("facts, read", [
    (["I see a red key", "there is a blue door ahead"], ["observed red key", "observed blue door"]),
    (["the agent is carrying the blue key", "no green door in view", "the walls are grey"],
     ["carrying blue key"]),
    (["nothing has been seen yet"], ["observed nothing"]),
    (["the agent carries the red key and sees a blue door"],
     ["observed blue door", "carrying red key"]),
    (["observed red key", "observed red door", "carrying purple key"],
     ["observed red key", "observed red door", "carrying purple key"]),
])
def test_grid_reader(facts, read):
    assert read_free_grid_facts(facts) == read


@pytest.mark.parametrize("facts, message", [
    (["a door is visible"], "without its colour"),
    (["the agent carries a red box"], "keys only"),
    (["I see a red key", "there is no red key"], "contradict"),
])
def test_grid_reader_refuses_by_name(facts, message):
    with pytest.raises(ValueError, match=message):
        read_free_grid_facts(facts)


def _with_negations(situation: V.Situation) -> list[list[str]]:
    """The situation's facts, then with every absent fact said negated (two wordings)."""
    absent = [f for f in V.FACTS if f not in situation.facts and f not in (V.HOLDING,
                                                                           V.NOT_HOLDING)]
    plain = list(situation.facts)
    return [plain] + [plain + [NEGATED[f][k % len(NEGATED[f])] for f in absent]
                      for k in range(2)]


def _ruled_out(option: Option, facts: tuple[str, ...]) -> bool:
    """An option the facts rule out: Pick holding or out of reach, Place or Navigate(sink)
    with an empty hand (the apple not in the sink), Place away from the sink."""
    holding, in_sink = V.HOLDING in facts, V.APPLE_IN_SINK in facts
    if option is Option.PICK:
        return holding or V.APPLE_IN_REACH not in facts
    if option is Option.PLACE:
        return not in_sink and (not holding or V.NEAR_SINK not in facts)
    if option is Option.NAVIGATE_SINK:
        return not holding
    return holding


def test_lenient_never_answers_an_option_the_facts_rule_out():
    """The bundled LLM for real, reading free text (`--lenient` = read_facts "free")."""
    planner = Planner(PlannerConfig(read_facts="free"))
    for situation in V.consistent_situations():
        for facts in _with_negations(situation):
            option = planner.plan(facts).option
            assert not _ruled_out(option, situation.facts), (facts, option)
            assert option is situation.answer, (facts, option)


def test_plan_cli_lenient_reads_a_negation_as_a_negation():
    """The issue's case: holding and "not near the sink" was answered Place(apple, sink)."""
    out = subprocess.run([sys.executable, "-m", "when2ask_manip.cli", "plan", "--lenient",
                          "--facts", json.dumps(["robot is holding the apple",
                                                 "robot is not near the sink"]), "--json"],
                         capture_output=True, text=True, check=True).stdout
    record = json.loads(out.strip().splitlines()[-1])
    assert record["option"] == "Navigate(sink)"
    assert record["facts_read"] == [V.HOLDING]
