"""The mediator MDP: eq. 1 rewards, option switching, frame stacking, baseline asking patterns.

The planner here is the ground-truth rule (a stand-in for unit tests of the MDP's own logic);
the real LLM planner runs in test_evaluate.py."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator, RandomMediator
from when2ask_manip.mediator.evaluate import run_episode
from when2ask_manip.mediator.protocol import ASK, NOT_ASK
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.options import Option
from when2ask_manip.planner.vocabulary import correct_option


@dataclass
class _Plan:
    option: Option


class ScriptedPlanner:
    """Answers from a fixed list (then the ground truth); records what it was asked."""

    def __init__(self, answers=()):
        self.answers = list(answers)
        self.calls = []

    def __call__(self, facts, current):
        self.calls.append((facts, current))
        return _Plan(self.answers.pop(0) if self.answers else correct_option(facts))


@pytest.fixture
def make_env():
    envs = []

    def make(planner, penalty=0.25, **kw):
        env = MediatorEnv(planner, MediatorConfig(penalty=penalty, depth_size=32, split="test",
                                                  **kw))
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


def test_eq1_reward_on_hand_made_sequence(make_env):
    planner = ScriptedPlanner([Option.NAVIGATE_TABLE, Option.NAVIGATE_TABLE, Option.PICK])
    env = make_env(planner)
    obs, info = env.reset(seed=0, options={"spec_index": 0})
    assert info["option"] is None
    # No option yet: the first step asks even when told not to; a new option costs nothing.
    _, r, *_, info = env.step(NOT_ASK)
    assert info["asked"] and info["option"] == "Navigate(table)" and r == 0.0
    # Ask, same answer: penalised by lambda.
    _, r, *_, info = env.step(ASK)
    assert r == pytest.approx(-0.25) and info["interactions"] == 2
    # Not asking keeps the option and costs nothing.
    _, r, *_, info = env.step(NOT_ASK)
    assert r == 0.0 and info["option"] == "Navigate(table)" and not info["asked"]
    # Ask, new answer: no penalty, the option switches.
    _, r, *_, info = env.step(ASK)
    assert r == 0.0 and info["option"] == "Pick(apple)" and info["option_steps"] == 1
    assert [c[1] for c in planner.calls] == [None, Option.NAVIGATE_TABLE, Option.NAVIGATE_TABLE]


def test_ask_cost_adds_to_eq1_on_every_ask(make_env):
    planner = ScriptedPlanner([Option.NAVIGATE_TABLE, Option.NAVIGATE_TABLE, Option.PICK])
    env = make_env(planner, ask_cost=0.5)
    env.reset(seed=0, options={"spec_index": 0})
    rewards = [env.step(a)[1] for a in (NOT_ASK, ASK, NOT_ASK, ASK)]
    assert rewards == pytest.approx([-0.5, -0.75, 0.0, -0.5])


def test_frame_stack_resets_at_episode_start(make_env):
    env = make_env(ScriptedPlanner())
    obs, _ = env.reset(seed=1)
    assert obs["depth"].shape == (5, 32, 32) and obs["sensors"].shape == (5 * 24,)
    assert all(np.array_equal(obs["sensors"][:24], obs["sensors"][24 * k:24 * (k + 1)])
               for k in range(5))
    for _ in range(3):
        obs, *_ = env.step(ASK)
    assert not np.array_equal(obs["sensors"][:24], obs["sensors"][-24:])
    obs, _ = env.reset(seed=2)
    assert all(np.array_equal(obs["sensors"][:24], obs["sensors"][24 * k:24 * (k + 1)])
               for k in range(5))
    assert env.observation_space.contains(obs)


def test_bad_action(make_env):
    env = make_env(ScriptedPlanner())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 2"):
        env.step(2)


def test_hardcoded_asks_exactly_at_terminations(make_env):
    env = make_env(ScriptedPlanner())
    policy = HardCodedMediator()
    obs, info = env.reset(seed=3, options={"spec_index": 3})
    asks, done_before = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs, info)
        done_before.append(info["option"] is None or info["option_done"])
        obs, r, terminated, truncated, info = env.step(action)
        asks.append(info["asked"])
    assert asks == done_before
    assert info["stage3"] and sum(asks) == 4  # one ask per option of the task


def test_always_and_random_patterns(make_env):
    env = make_env(ScriptedPlanner())
    always = run_episode(env, AlwaysMediator(), seed=4, spec_index=4)
    assert always["interactions"] == always["steps"] and always["stage3"]
    # its asks by kind: all counted, the first one forced (no option yet), most repeats
    kinds = always["asks"]
    assert sum(kinds.values()) == always["interactions"] and kinds["forced_new"] >= 1
    assert kinds["free_repeat"] > kinds["free_new"]
    rand = run_episode(env, RandomMediator(0.5, seed=0), seed=5, spec_index=5)
    assert 0.4 < rand["interactions"] / rand["steps"] < 0.6


def test_options_mode_picks_options_without_a_planner():
    """The Never baseline's MDP: the action is the option; nothing asks the LLM."""
    env = MediatorEnv(None, MediatorConfig(depth_size=32, split="test", mode="options"))
    try:
        assert env.action_space.n == 4
        env.reset(seed=0, options={"spec_index": 0})
        order = list(Option)
        _, r, *_, info = env.step(order.index(Option.NAVIGATE_TABLE))
        assert info["option"] == "Navigate(table)" and info["interactions"] == 0
        _, _, *_, info = env.step(order.index(Option.NAVIGATE_TABLE))
        assert info["option_steps"] == 2  # same option: it keeps running
        _, _, *_, info = env.step(order.index(Option.PICK))
        assert info["option"] == "Pick(apple)" and info["option_steps"] == 1
        assert info["interactions"] == 0 and not info["asked"]
        with pytest.raises(ValueError, match="allowed: 0-3"):
            env.step(7)
    finally:
        env.close()


def test_ask_mode_needs_a_planner():
    with pytest.raises(ValueError, match="needs a planner"):
        MediatorEnv(None, MediatorConfig(depth_size=32))
    with pytest.raises(ValueError, match="mode='sometimes'"):
        MediatorConfig(mode="sometimes")


def test_option_status_reports_the_termination_test_and_elapsed_share():
    env = MediatorEnv(ScriptedPlanner(), MediatorConfig(depth_size=32, split="test",
                                                        option_status=True))
    try:
        obs, info = env.reset(seed=3, options={"spec_index": 3})
        assert env.observation_space.contains(obs)
        assert obs["status"].tolist() == [0.0, 0.0]  # no option yet
        policy = HardCodedMediator()
        limit = None
        terminated = truncated = False
        seen_done = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            limit = env.skills[env.option].time_limit
            # The flag is the step's termination test; the share counts the option's steps.
            assert obs["status"][0] == float(info["option_done"])
            assert obs["status"][1] == pytest.approx(min(1.0, info["option_steps"] / limit))
            seen_done = seen_done or bool(info["option_done"])
        assert seen_done and info["stage3"]
    finally:
        env.close()


def test_option_status_off_keeps_the_observation_keys():
    space = MediatorEnv(ScriptedPlanner(), MediatorConfig(depth_size=32)).observation_space
    assert sorted(space.spaces) == ["depth", "option", "sensors"]
    with pytest.raises(ValueError, match="option_status='yes'"):
        MediatorConfig(option_status="yes")


def test_habitat_definitions_run_habitats_experts_and_facts():
    """MediatorConfig.skill_definitions="habitat" (--skill-rules habitat): the scripted
    options are habitat's (Navigate stopping on NavToObjSuccess, Pick and Place driving the
    base), and the planner reads the facts that hand over where those start; a Hard-coded
    episode of them reaches the sink."""
    from when2ask_manip.skills.experts import MobileExpert
    from when2ask_manip.skills.navigate import NavigateExpert

    planner = ScriptedPlanner()
    env = MediatorEnv(planner, MediatorConfig(depth_size=32, split="test",
                                              skill_definitions="habitat"))
    try:
        assert isinstance(env.skills[Option.PICK], MobileExpert)
        assert isinstance(env.skills[Option.PLACE], MobileExpert)
        nav = env.skills[Option.NAVIGATE_TABLE]
        assert isinstance(nav, NavigateExpert) and nav.habitat
        record = run_episode(env, HardCodedMediator(), seed=0, spec_index=0)
        assert record["stage3"], record
        trace = env.core.trace
        assert [t["option"] for t in trace] == [o.value for o in (
            Option.NAVIGATE_TABLE, Option.PICK, Option.NAVIGATE_SINK, Option.PLACE)]
        assert all(t["success"] for t in trace), trace
    finally:
        env.close()


def test_fact_input_encodes_the_facts_now_and_at_the_last_ask():
    """obs["facts"]: the translator's facts as a multi-hot over FACTS, then those it said at
    the last ask (zeros before any); a saved state restores both halves."""
    from when2ask_manip.planner.vocabulary import FACTS

    env = MediatorEnv(ScriptedPlanner(), MediatorConfig(depth_size=32, split="test",
                                                        fact_input=True))
    try:
        obs, info = env.reset(seed=4, options={"spec_index": 4})
        assert env.observation_space.contains(obs) and obs["facts"].shape == (2 * len(FACTS),)
        assert obs["facts"][len(FACTS):].sum() == 0  # no ask yet

        def multi_hot(facts):
            return [float(f in facts) for f in FACTS]

        policy = HardCodedMediator()
        asked_facts = None
        changed = 0
        terminated = truncated = False
        while not (terminated or truncated) and changed < 3:
            before = env.core.facts()
            action = policy.act(obs, info)
            obs, _, terminated, truncated, info = env.step(action)
            if info["asked"]:
                asked_facts = multi_hot(before)  # what the planner read at this ask
            assert obs["facts"][:len(FACTS)].tolist() == multi_hot(info["facts"])
            assert obs["facts"][len(FACTS):].tolist() == asked_facts
            changed += bool(info["asked"]) and info["option_steps"] == 1
        assert changed >= 2  # several asks seen, each with its own facts
        state = env.core.get_state()
        saved = obs["facts"].copy()
        for _ in range(5):
            env.step(ASK)
        restored, _ = env.core.set_state(state)
        assert restored["facts"].tolist() == saved.tolist()
    finally:
        env.close()


def test_keep_unless_changed_counts_an_ask_only_where_the_facts_changed():
    """Always under keep_unless_changed asks only where it must or where the last step's facts
    differ from the step before's; those asks are the ones that can change the option."""
    env = MediatorEnv(ScriptedPlanner(), MediatorConfig(depth_size=32, split="test",
                                                        keep_unless_changed=True))
    try:
        obs, info = env.reset(seed=5, options={"spec_index": 5})
        assert info["facts_changed"]  # the first step's facts are new
        policy = AlwaysMediator()
        terminated = truncated = False
        steps = asks = 0
        while not (terminated or truncated):
            free = info["option"] is not None and not info["option_done"]
            changed = info["facts_changed"]
            obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
            steps += 1
            asks += info["asked"]
            assert info["asked"] == (not free or changed)
        assert info["stage3"] and asks < steps / 5  # Always, but only on changes
    finally:
        env.close()


def test_mark_forced_is_one_exactly_where_the_policy_cannot_change_the_ask():
    """obs["forced"] under asks at termination and keep_unless_changed: where it is 1 the
    step asks (or keeps) whatever the action; where it is 0 the action decides."""
    config = MediatorConfig(depth_size=32, split="test", keep_unless_changed=True,
                            ask_on_termination=True, mark_forced=True)
    env = MediatorEnv(ScriptedPlanner(), config)
    assert env.observation_space["forced"].shape == (1,)
    rng = np.random.default_rng(0)
    try:
        obs, info = env.reset(seed=5, options={"spec_index": 5})
        terminated = truncated = False
        free = forced_asks = 0
        while not (terminated or truncated):
            must_ask = info["option"] is None or info["option_done"]
            action = int(rng.integers(2))
            obs_before = obs
            obs, _, terminated, truncated, info = env.step(action)
            if obs_before["forced"][0]:
                assert info["asked"] == must_ask  # the action did not matter
                forced_asks += must_ask
            else:
                assert info["asked"] == (action == ASK)
                free += 1
        assert free > 0 and forced_asks > 0
    finally:
        env.close()


def test_fact_input_off_adds_no_key():
    space = MediatorEnv(ScriptedPlanner(), MediatorConfig(depth_size=32)).observation_space
    assert "facts" not in space.spaces


def _assert_a_saved_state_replays_the_facts(env):
    state = env.core.get_state()
    after = env.core.facts()
    env.step(NOT_ASK)
    env.core.set_state(state)
    assert env.core.facts() == after


def test_noisy_translator_drops_and_negates_seeded_and_once_a_step():
    """MediatorConfig.translator_noise: the planner reads the noisy facts; the noise is drawn
    once a step (the same facts for every reader of that step), from the episode's seed, and
    a saved state replays it."""
    from when2ask_manip.mediator.tasks.pickplace.translator import noisy_facts, translate
    from when2ask_manip.planner import vocabulary as V

    rng = np.random.default_rng(0)
    facts = [V.APPLE_VISIBLE, V.APPLE_IN_REACH, V.NOT_HOLDING, V.NEAR_TABLE]
    assert noisy_facts(facts, 0.0, rng) == facts
    drawn = [noisy_facts(facts, 1.0, rng) for _ in range(200)]
    assert all(d in ([], [V.HOLDING]) for d in drawn)  # others dropped, holding dropped/negated
    assert 60 < sum(d == [V.HOLDING] for d in drawn) < 140

    def run(seed):
        planner = ScriptedPlanner()
        env = MediatorEnv(planner, MediatorConfig(depth_size=32, split="test",
                                                  translator_noise=0.3))
        try:
            env.reset(seed=seed)
            seen, changed = [], 0
            for _ in range(30):
                _, _, term, trunc, info = env.step(ASK)
                assert info["facts"] == env.core.facts()  # one draw a step, whoever reads
                clean = translate(env.core.env.privileged_state())
                assert set(info["facts"]) - set(clean) <= {V.HOLDING, V.NOT_HOLDING}
                changed += info["facts"] != clean
                seen.append(info["facts"])
                if term or trunc:
                    break
            _assert_a_saved_state_replays_the_facts(env)
            return seen, [f for f, _ in planner.calls], changed
        finally:
            env.close()

    first = run(3)
    assert first[2] > 0  # p = 0.3 over 30 steps changes some fact
    assert run(3) == first


def test_paraphrasing_translator_reads_back_to_the_expert_facts():
    """MediatorConfig.translator_phrasing: each step's facts are a free-form wording of the
    expert translator's (the free reader gets them back exactly), the same facts read the
    same within an episode and differ between episodes, and a saved state replays them."""
    from when2ask_manip.mediator.tasks.pickplace.translator import translate
    from when2ask_manip.planner.free_facts import read_free_facts

    def planner(facts, current):  # the ground truth, read as --read-facts free reads
        return _Plan(correct_option(list(read_free_facts(facts).facts)))

    def run(seed):
        env = MediatorEnv(planner, MediatorConfig(
            depth_size=32, split="test", translator_phrasing="free_caption"))
        try:
            env.reset(seed=seed)
            wording: dict[tuple, list] = {}
            for _ in range(40):
                _, _, term, trunc, info = env.step(ASK)
                clean = translate(env.core.env.privileged_state())
                assert info["facts"] != clean
                assert list(read_free_facts(info["facts"]).facts) == clean
                assert wording.setdefault(tuple(clean), info["facts"]) == info["facts"]
                if term or trunc:
                    break
            _assert_a_saved_state_replays_the_facts(env)
            return wording
        finally:
            env.close()

    first = run(3)
    assert run(3) == first and run(4) != first
