"""AskDiagnostics: which decisions were forced, where the facts had changed, and the
advantages of the asks and keeps in each case."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.mediator.ask_diagnostics import AskDiagnostics, explained_variance
from when2ask_manip.mediator.protocol import ASK, NOT_ASK


def _info(option="Pick(apple)", facts=("a",), asked=False, done=False):
    return {"option": option, "facts": list(facts), "asked": asked, "option_done": done}


def test_forced_and_changed_decisions_and_their_advantages():
    """One env, six decisions: the first is forced (no option), the fourth too (the option's
    test passed and asks at termination are on); the facts change after the second."""
    diag = AskDiagnostics(1, ask_on_termination=True)
    steps = [_info(facts=("a",), asked=True),  # 0: forced first ask, facts a
             _info(facts=("b",)),  # 1: free keep, facts still a at decision
             _info(facts=("b",), done=True),  # 2: free, facts b != a: changed
             _info(facts=("b",), asked=True),  # 3: forced (test passed at 2)
             _info(facts=("b",)),  # 4: free, unchanged (asked at b)
             _info(facts=("c",))]  # 5: free, unchanged at decision (b)
    for info in steps:
        diag.on_step([info], [False])
    actions = np.array([[ASK], [NOT_ASK], [ASK], [NOT_ASK], [ASK], [NOT_ASK]])
    adv = np.array([[9.0], [0.5], [2.0], [9.0], [-1.0], [0.25]])
    out = diag.summary(actions, adv, adv, adv)  # a critic that fits the returns exactly
    assert out["forced_share"] == pytest.approx(2 / 6)
    assert out["ask_rate_free"] == pytest.approx(2 / 4)
    assert out["changed_share_free"] == pytest.approx(1 / 4)
    assert (out["ask_changed_n"], out["ask_changed_adv"], out["ask_changed_positive"]) == \
        (1, 2.0, 1.0)
    assert (out["ask_unchanged_n"], out["ask_unchanged_adv"]) == (1, -1.0)
    assert (out["keep_unchanged_n"], out["keep_unchanged_adv"]) == (2, pytest.approx(0.375))
    assert out["keep_changed_n"] == 0 and out["keep_changed_adv"] is None
    assert out["explained_variance"] == pytest.approx(1.0)


def test_an_episode_end_forces_the_next_decision_and_forgets_the_facts():
    diag = AskDiagnostics(2, ask_on_termination=False)
    diag.on_step([_info(asked=True), _info(asked=True)], [False, False])  # both forced
    diag.on_step([_info(facts=("z",)), _info()], [True, False])  # env 0 ends
    diag.on_step([_info(asked=True), _info(done=True)], [False, False])
    diag.on_step([_info(), _info()], [False, False])
    forced = np.array([r[0] for r in diag._rows])
    # env 0: forced after its end; env 1: its test passed, but asks at termination are off
    assert forced.tolist() == [[True, True], [False, False], [True, False], [False, False]]


def test_explained_variance():
    r = np.array([1.0, 2.0, 3.0])
    assert explained_variance(r, r) == 1.0
    assert explained_variance(np.full(3, 2.0), r) == pytest.approx(0.0)
    assert np.isnan(explained_variance(r, np.ones(3)))
