"""The hand-off video: each ask labelled with what it did and whose, replayed from records."""

from __future__ import annotations

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.tasks.pickplace.asks import ask_label
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig
from when2ask_manip.mediator.tasks.pickplace.handoff_video import ask_labels, write_handoff_video
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv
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


def test_replayed_records_label_every_ask(tmp_path):
    """Hard-coded asks only where its option ended (each forced); Always's asks in between
    are its own and mostly keep the option; the two replay side by side into one video."""
    config = MediatorConfig(depth_size=32, split="test", ask_on_termination=True,
                            replay_seeds=(2,))
    venv = VecMediatorEnv(rule_planner, config, engine=EngineConfig(num_envs=1, workers=0))
    try:
        hard, always = (evaluate(venv, p, 1, 2, progress=False)["episodes"][0]
                        for p in (HardCodedMediator(), AlwaysMediator()))
    finally:
        venv.close()
    labels = ask_labels(hard)
    assert len(labels) == hard["interactions"] >= 4
    assert all(label.endswith("(forced)") for label in labels)
    assert sum(" -> " in label for label in labels) >= 4  # the four options
    assert len(ask_labels(always)) == always["interactions"]
    own = [label for label in ask_labels(always) if label.endswith("(policy)")]
    assert own and sum("keeps" in label for label in own) > len(own) / 2
    info = write_handoff_video(tmp_path / "v.mp4", hard, always, config, ("a", "b"),
                               stride=400)
    assert (tmp_path / "v.mp4").stat().st_size > 0 and info["seed"] == 2
    assert "replay" not in info["left"] and info["left"]["ask_labels"] == labels
