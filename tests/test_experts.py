"""Scripted experts: stage rewards, terminations and the fixed-order chain (on the mediator env,
rules.chain_episode)."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.mediator.tasks.pickplace.rules import chain_episode, fixed_order_env
from when2ask_manip.options import TASK_ORDER, Option
from when2ask_manip.skills.catalog import is_option_done
from when2ask_manip.skills.expert_actions import GRIP_OPEN
from when2ask_manip.skills.navigate import NavigateExpert
from when2ask_manip.skills.pick import PickExpert
from when2ask_manip.task import STAGE_REWARDS


@pytest.fixture(scope="module")
def chain_env():
    """The scripted fixed-order chain on test specs (Hard-coded asking fixed_order_plan)."""
    env = fixed_order_env(split="test")
    yield env
    env.close()


def test_chain_pays_stage_rewards_once_in_order(chain_env):
    paid = []

    def record(env, label, reward, info):
        if reward:
            paid.append((reward, label, info["stage"], info["stage1"], info["stage2"],
                         info["stage3"]))

    result = chain_episode(chain_env, seed=0, spec_index=0, on_step=record)
    assert result["end"] == "success" and result["stage3"]
    assert [o["option"] for o in result["options"]] == [o.value for o in TASK_ORDER]
    assert [p[0] for p in paid] == list(STAGE_REWARDS)
    # Stage1 while picking, Stage2 on the way to the sink, Stage3 while placing.
    assert [p[1:] for p in paid] == [
        ("Pick(apple)", 1, True, False, False),
        ("Navigate(sink)", 2, True, True, False),
        ("Place(apple, sink)", 3, True, True, True),
    ]


def test_dropping_the_apple_on_the_floor_terminates(physics_env):
    obs, _ = physics_env.reset(seed=1, options={"spec_index": 3})
    for skill in (NavigateExpert(Option.NAVIGATE_TABLE), PickExpert()):
        skill.reset(physics_env)
        for _ in range(skill.time_limit):
            obs, r, term, trunc, info = physics_env.step(skill.act(obs, physics_env))
            if skill.is_done(physics_env.privileged_state(), info["stop"]):
                break
    assert info["stage1"] and physics_env.privileged_state().holding
    back = np.zeros(12)
    back[0], back[10] = -1.0, 1.0  # reverse away from the table, still holding
    for _ in range(15):
        physics_env.step(back)
    drop = np.zeros(12)
    drop[10] = GRIP_OPEN
    for _ in range(30):
        obs, r, term, trunc, info = physics_env.step(drop)
        if term:
            break
    assert term and not info["stage3"] and r == 0.0
    assert physics_env.privileged_state().on_floor


def test_termination_tests(physics_env):
    physics_env.reset(seed=0)
    state = physics_env.privileged_state()
    assert not is_option_done(Option.PICK, state, stop=True)  # not holding
    assert not is_option_done(Option.PLACE, state, stop=True)  # apple still on the table
    assert is_option_done(Option.NAVIGATE_TABLE, state, stop=True)
    assert not is_option_done(Option.NAVIGATE_SINK, state, stop=False)


def test_chain_on_a_few_test_specs(chain_env):
    for k in (5, 40, 77):
        steps: dict[str, int] = {}

        def count(env, label, reward, info, steps=steps):
            steps[label] = steps.get(label, 0) + 1

        result = chain_episode(chain_env, seed=k, spec_index=k, on_step=count)
        assert result["stage3"], (k, result["end"])
        assert steps["Navigate(table)"] <= 400
        assert sum(steps.values()) == result["env_steps"]


@pytest.mark.slow
def test_scripted_chain_reaches_stage3_on_95_percent_of_test_specs(chain_env):
    results = [chain_episode(chain_env, seed=k, spec_index=k) for k in range(100)]
    rate = sum(r["stage3"] for r in results) / len(results)
    assert rate >= 0.95, [r["end"] for r in results if not r["stage3"]]
