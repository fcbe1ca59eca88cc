"""The asking protocol's rules (mediator/protocol.py): when a step asks under decide_every,
what is forced, the facts watch's pending change; the rule on real Pick&Place and MiniGrid
episodes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from when2ask_manip.mediator.protocol import (
    ASK,
    NOT_ASK,
    FactsWatch,
    TaskMediatorConfig,
    asks,
    forced_decision,
)

EVERY_10 = TaskMediatorConfig(decide_every=10)


def _info(**kw) -> dict:
    return {"option": "Pick", "option_done": False, "option_steps": 20, "facts_changed": False,
            "facts_pending": True, **kw}


def test_decide_every_counts_an_ask_every_nth_step_with_a_change_pending():
    assert asks(EVERY_10, ASK, _info())
    assert not asks(EVERY_10, ASK, _info(option_steps=25))  # between two decisions
    assert not asks(EVERY_10, ASK, _info(facts_pending=False))  # nothing new to act on
    assert not asks(EVERY_10, NOT_ASK, _info())
    assert asks(EVERY_10, NOT_ASK, _info(option=None))  # no option: it must ask
    assert not forced_decision(EVERY_10, _info())
    assert forced_decision(EVERY_10, _info(option_steps=25))
    assert forced_decision(EVERY_10, _info(facts_pending=False))
    assert asks(TaskMediatorConfig(), ASK, _info(option_steps=25, facts_pending=False))  # off


def test_decide_every_and_keep_unless_changed_are_exclusive():
    with pytest.raises(ValueError, match="decide_every=10 and keep_unless_changed=True"):
        TaskMediatorConfig(decide_every=10, keep_unless_changed=True)
    with pytest.raises(ValueError, match="decide_every=-1 is not allowed"):
        TaskMediatorConfig(decide_every=-1)


def test_the_watch_says_whether_a_change_awaits_an_ask():
    watch = FactsWatch()
    watch.see(["a"])
    assert watch.pending  # no ask yet
    watch.ask()
    assert not watch.pending
    watch.see(["a"])
    assert not watch.pending and not watch.changed
    watch.see(["b", "a"])
    assert watch.pending and watch.changed
    watch.see(["a", "b"])  # the same set: unchanged, still pending
    assert watch.pending and not watch.changed
    again = FactsWatch.from_state(watch.get_state())
    assert (again.last, again.changed, again.asked, again.pending) == (
        watch.last, watch.changed, watch.asked, True)


def _check_rule(step, reset, every: int, seeds) -> tuple[int, int]:
    """Random actions: a step asks where it must, else exactly where the action asks on an
    N-th option step with a change pending; obs["forced"] says which."""
    rng = np.random.default_rng(0)
    free = forced = 0
    for seed in seeds:
        obs, info = reset(seed)
        done = False
        while not done:
            action = int(rng.integers(2))
            must = info["option"] is None or info["option_done"]
            may = info["facts_pending"] and info["option_steps"] % every == 0
            before = obs["forced"][0]
            obs, _, term, trunc, info = step(action)
            done = term or trunc
            assert info["asked"] == (must or (action == ASK and may))
            assert bool(before) == (must or not may)
            free += not before
            forced += bool(before)
    return free, forced


def test_decide_every_on_pick_and_place_episodes():
    from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
    from when2ask_manip.mediator.tasks.pickplace.rules import fixed_order_plan

    env = MediatorEnv(fixed_order_plan, MediatorConfig(
        depth_size=32, split="test", decide_every=10, ask_on_termination=True,
        mark_forced=True))
    try:
        free, forced = _check_rule(env.step, lambda s: env.reset(seed=s, options={
            "spec_index": s}), 10, (5,))
    finally:
        env.close()
    assert free > 0 and forced > free


def test_decide_every_on_minigrid_episodes():
    from when2ask_manip.mediator.task_env import TaskMediatorEnv
    from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask
    from when2ask_manip.mediator.tasks.minigrid.translator import expert_plan

    @dataclass
    class Answer:
        option: str

    def planner(facts, current, skills):  # the expert rule (a stand-in for the LLM)
        return Answer(expert_plan(facts))

    env = TaskMediatorEnv(MiniGridTask("colored-door-key"), planner, TaskMediatorConfig(
                              option_status=True, ask_on_termination=True, decide_every=5,
                              mark_forced=True))
    free, forced = _check_rule(env.step, lambda s: env.reset(seed=s), 5, (10000, 10001))
    assert free > 0 and forced > free
