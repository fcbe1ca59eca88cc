"""One mediator MDP class for every task: both tasks' envs are AskingMDP with their core, the
step written once (the step's behaviour itself: test_env.py, test_task_env.py, test_new_task.py)."""

from __future__ import annotations

import pytest

from when2ask_manip.mediator.mdp import AskingMDP, check_action
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.tasks.pickplace.env import MediatorEnv


@pytest.mark.parametrize("cls", [MediatorEnv, TaskMediatorEnv])
def test_each_task_env_is_the_one_mdp_with_its_core(cls):
    assert issubclass(cls, AskingMDP)
    # the ask rule, the planner call and the hand-over are AskingMDP's alone
    for name in ("step", "reset", "record", "close"):
        assert name not in vars(cls), f"{cls.__name__} redefines {name}"


def test_bad_actions_are_named_with_what_is_allowed():
    with pytest.raises(ValueError, match=r"action 2; allowed: 0 \(not ask\), 1 \(ask\)"):
        check_action("ask", 2, ["a", "b"])
    with pytest.raises(ValueError, match=r"allowed: 0-1, the options \['a', 'b'\]"):
        check_action("options", 5, ["a", "b"])
    check_action("options", 1, ["a", "b"])  # a valid option index passes
