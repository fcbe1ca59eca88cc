"""The yardsticks: exact episode snapshots (env, mediator core, engine lanes), asks at
termination, the restart rule, the OnChange baseline and the oracle headroom search.

The planner is the ground-truth rule (these test the mediator's own logic; the real LLM runs
through the engine in test_evaluate.py)."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.engine import episode_schedule
from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.mediator.baselines import HardCodedMediator, OnChangeMediator
from when2ask_manip.mediator.evaluate import run_episode
from when2ask_manip.mediator.protocol import ASK, NOT_ASK, starts_option
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.oracle import OracleSearch, stage_reached
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.actor import make_actor

SMALL = MediatorConfig(split="test", depth_size=32, max_episode_steps=150)


def _rule_many(queries):
    return [rule_planner(f, o) for f, o in queries]


def test_env_state_replays_the_same_steps_exactly():
    """get_state mid-episode (apple in hand: the grasp weld is part of it), set_state on
    another env: the same actions give bit-identical observations, rewards and infos."""
    a = PickPlaceEnv(split="test", depth_size=32)
    b = PickPlaceEnv(split="test", depth_size=32)
    rng = np.random.default_rng(0)
    try:
        a.reset(seed=5, options={"spec_index": 5})
        b.reset(seed=1, options={"spec_index": 40})  # another layout, overwritten by set_state
        a.start_holding()
        for _ in range(20):
            a.step(rng.uniform(-1, 1, 12))
        state = a.get_state()
        actions = rng.uniform(-1, 1, (30, 12))
        b.set_state(state)
        for act in actions:
            oa, ra, ta, tra, ia = a.step(act)
            ob, rb, tb, trb, ib = b.step(act)
            assert all(np.array_equal(oa[k], ob[k]) for k in oa)
            assert (ra, ta, tra, ia) == (rb, tb, trb, ib)
    finally:
        a.close()
        b.close()


@pytest.mark.parametrize(("actor", "b_was_reset"),
                         [("scripted", True), ("scripted", False), ("learned", True)])
def test_mediator_state_replays_the_same_steps_exactly(actor, b_was_reset):
    """MediatorCore.get_state after 60 Hard-coded steps, set_state on a second mediator env
    (its own skills, mid another episode, or never reset: the oracle restores onto such
    cores): the same 60 steps follow, observation for observation (the skills' recurrent
    states and the experts' plans are part of it)."""
    a = MediatorEnv(rule_planner, SMALL, skills=make_actor(actor))
    b = MediatorEnv(rule_planner, SMALL, skills=make_actor(actor))
    policy = HardCodedMediator()
    try:
        obs, info = a.reset(seed=3, options={"spec_index": 3})
        if b_was_reset:
            b.reset(seed=8, options={"spec_index": 8})
        for _ in range(60):
            obs, _, _, _, info = a.step(policy.act(obs, info))
        state = a.core.get_state()

        def run(env):
            o, i, out = obs, info, []
            for _ in range(60):
                o, r, term, trunc, i = env.step(policy.act(o, i))
                out.append((o, r, term, trunc, i))
                if term or trunc:
                    break
            return out

        first = run(a)
        b.core.set_state(state)
        second = run(b)
        assert len(first) == len(second)
        for (oa, *ra), (ob, *rb) in zip(first, second, strict=True):
            assert all(np.array_equal(oa[k], ob[k]) for k in oa)
            assert ra == rb
    finally:
        a.close()
        b.close()


def test_engine_lanes_move_a_state_to_another_env_exactly():
    """VecMediatorEnv.snapshot of env 0 restored into env 1 (the learned actor's recurrent
    state moves with it): env 1 then steps as env 0 did from there. Each runs alone (batch
    1), because a batched forward agrees across batch positions only to float rounding."""
    venv = VecMediatorEnv(rule_planner, SMALL, actor="learned",
                          engine=EngineConfig(num_envs=2, workers=0))
    try:
        venv.clear_schedule()
        venv.start_episodes({0: (4, {"spec_index": 4}), 1: (9, {"spec_index": 9})})
        for _ in range(40):
            venv.step_envs({0: NOT_ASK})
        state = venv.snapshot([0])[0]
        runs = []
        for k in (0, 1):
            if k == 1:
                venv.restore({1: state})
            out = []
            for t in range(40):
                (o, r, done, info), = venv.step_envs({k: int(t % 7 == 0)}).values()
                out.append((o, r, done, info["option"], info["facts"]))
                if done:
                    break
            runs.append(out)
        assert len(runs[0]) == len(runs[1])
        for (oa, *ra), (ob, *rb) in zip(*runs, strict=True):
            assert all(np.array_equal(oa[k], ob[k]) for k in oa)
            assert ra == rb
    finally:
        venv.close()


class _NeverAsks:
    name = "never-asks"

    def reset(self, seed=None, slot=0):
        pass

    def act(self, obs, info, slot=0):
        return NOT_ASK


def test_ask_on_termination_asks_when_the_option_ends():
    """A policy that never asks: with ask_on_termination the mediator asks at every
    termination (the scripted chain moves on past Navigate(table)); without it, only the
    first, forced ask, and the first option runs on."""
    runs = {}
    for flag in (False, True):
        cfg = MediatorConfig(split="test", depth_size=32, max_episode_steps=400,
                             ask_on_termination=flag)
        env = MediatorEnv(rule_planner, cfg)
        try:
            runs[flag] = run_episode(env, _NeverAsks(), seed=2, spec_index=2)
        finally:
            env.close()
    assert runs[False]["interactions"] == 1
    assert [t["option"] for t in runs[False]["options"]] == [Option.NAVIGATE_TABLE.value]
    assert runs[True]["interactions"] >= 2
    assert runs[True]["options"][1]["option"] == Option.PICK.value


def test_an_ended_option_named_again_starts_afresh():
    """The restart rule: starts_option's truth table, and in the env an option whose test
    passed and which the planner names again begins at step 0 with a new trace entry."""
    nav = Option.NAVIGATE_TABLE
    assert starts_option(nav, None, False) and starts_option(Option.PICK, nav, False)
    assert not starts_option(nav, nav, False)  # still running: it goes on
    assert starts_option(nav, nav, True)  # ended: afresh
    assert not starts_option(None, nav, True)

    def same(facts, current):  # always names Navigate(table)
        return rule_planner([], None) if current is None else type(rule_planner([], None))(nav)

    env = MediatorEnv(same, MediatorConfig(split="test", depth_size=32, max_episode_steps=600))
    policy = HardCodedMediator()
    try:
        obs, info = env.reset(seed=1, options={"spec_index": 1})
        restarted = False
        for _ in range(600):
            done_before = info["option_done"]
            obs, _, term, trunc, info = env.step(policy.act(obs, info))
            if done_before:
                assert info["asked"] and info["option"] == nav.value
                assert info["option_steps"] == 1  # afresh: one step into the new run
                restarted = True
                break
            if term or trunc:
                break
        assert restarted, "Navigate(table) never passed its test in 600 steps"
        assert len(env.core.trace) == 2 and env.core.trace[0]["end"] == "done"
    finally:
        env.close()


def test_onchange_asks_at_termination_and_when_the_facts_change():
    p = OnChangeMediator()
    p.reset(0, slot=0)
    info = {"option": None, "option_done": False, "facts": ["a"]}
    assert p.act({}, info) == ASK  # nothing runs yet
    running = {"option": "Pick(apple)", "option_done": False}
    assert p.act({}, {**running, "facts": ["a"]}) == NOT_ASK
    assert p.act({}, {**running, "facts": ["b", "a"]}) == ASK  # a fact appeared
    assert p.act({}, {**running, "facts": ["a", "b"]}) == NOT_ASK  # order carries no meaning
    assert p.act({}, {**running, "option_done": True, "facts": ["a", "b"]}) == ASK
    with pytest.raises(ValueError, match="facts"):
        p.act({}, running)


def test_onchange_on_the_engine_asks_where_the_facts_change():
    """On the real scene: OnChange's asks include Hard-coded's, and each of its asks after
    the first came at termination or where the facts differed from the last ask's."""
    venv = VecMediatorEnv(rule_planner, SMALL, engine=EngineConfig(num_envs=1, workers=0))
    policy = OnChangeMediator()
    try:
        venv.clear_schedule()
        venv.start_episodes({0: (6, {"spec_index": 6})})
        policy.reset(6)
        last, asks = None, 0
        for _ in range(150):
            _, info, facts = venv.track(0)
            a = policy.act({}, info)
            if a == ASK:
                assert info["option"] is None or info["option_done"] or set(facts) != last
                last, asks = set(facts), asks + 1
            (_, _, done, info), = venv.step_envs({0: a}).values()
            if done:
                break
        assert asks >= 2
    finally:
        venv.close()


@pytest.mark.slow
def test_oracle_is_never_below_its_hardcoded_trajectory():
    """Two learned-actor episodes without gates: the search's result reaches at least the
    stage of the Hard-coded trajectory it started from, records where it switched, and each
    switch raised the stage."""
    cfg = MediatorConfig(split="test", depth_size=64, max_episode_steps=300)
    venv = VecMediatorEnv(rule_planner, cfg, actor="learned",
                          engine=EngineConfig(num_envs=4, workers=0),
                          nav_stop_gate="none", pick_grip_gate="none")
    try:
        records = OracleSearch(venv, _rule_many).run(episode_schedule(2, 0, "test"))
    finally:
        venv.close()
    for r in records:
        assert stage_reached(r) >= r["oracle_hardcoded_stage"]
        assert r["oracle_rollouts"] >= 1 + 0 * len(r["oracle_switches"])
        assert (stage_reached(r) > r["oracle_hardcoded_stage"]) == bool(r["oracle_switches"])
        assert r["interactions"] >= 1
        # every switch branch run is logged with the policy's inputs at its candidate
        log = r["oracle_candidates"]
        assert len(log) <= r["oracle_rollouts"] - 1
        for c in log:
            assert c["answer"] != c["option"] and c["option_steps"] >= 0
            assert set(c["sensors"]) >= {"apple_dist", "is_holding"} and c["facts"]
            assert 0 <= c["switch_stage"] <= 3 and 0 <= c["keep_stage"] <= 3
        for step in r["oracle_switches"]:  # a switch taken beat keeping at its candidate
            assert any(c["step"] == step and c["switch_stage"] > c["keep_stage"] for c in log)
