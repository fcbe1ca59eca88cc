"""The hand-off video's overlay: each ask labelled with what it did and whose it was."""

from __future__ import annotations

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.handoff_video import ask_label, record_episode
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.options import Option

NAV, PICK = Option.NAVIGATE_TABLE, Option.PICK


def test_ask_label_names_the_switch_and_whose_ask_it_was():
    ended = {"option_done": True}
    running = {"option_done": False}
    assert ask_label(None, NAV, running, True) == f">> ASK: - -> {NAV.value} (forced)"
    assert ask_label(NAV, PICK, ended, True) == f">> ASK: {NAV.value} -> {PICK.value} (forced)"
    assert ask_label(NAV, PICK, running, True) == \
        f">> ASK: {NAV.value} -> {PICK.value} (policy)"
    assert ask_label(NAV, NAV, running, True) == f">> ASK: keeps {NAV.value} (policy)"
    assert ask_label(NAV, NAV, ended, True) == f">> ASK: restarts {NAV.value} (forced)"
    assert ask_label(NAV, NAV, ended, False).endswith("(policy)")  # no asks at termination


def test_recorded_episode_labels_every_ask():
    """Hard-coded asks only where its option ended (each forced); Always's asks in between
    are its own and mostly keep the option."""
    env = MediatorEnv(rule_planner, MediatorConfig(depth_size=32, split="test",
                                                   ask_on_termination=True))
    try:
        _, hard = record_episode(env, HardCodedMediator(), 2, 2, stride=400, hold=1)
        _, always = record_episode(env, AlwaysMediator(), 2, 2, stride=400, hold=1)
    finally:
        env.close()
    assert len(hard["ask_labels"]) == hard["interactions"] >= 4
    assert all(label.endswith("(forced)") for label in hard["ask_labels"])
    assert sum(" -> " in label for label in hard["ask_labels"]) >= 4  # the four options
    assert len(always["ask_labels"]) == always["interactions"]
    own = [label for label in always["ask_labels"] if label.endswith("(policy)")]
    assert own and sum("keeps" in label for label in own) > len(own) / 2
