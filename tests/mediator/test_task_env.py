"""The task mediator MDP on MiniGrid: gymnasium conventions, eq. 1's penalty, forced first
ask, Hard-coded's asks at terminations, option time-outs, the training-seed draw."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from when2ask_manip.mediator.baselines import AlwaysMediator, HardCodedMediator
from when2ask_manip.mediator.protocol import ASK, NOT_ASK, TaskMediatorConfig
from when2ask_manip.mediator.task_env import TaskMediatorEnv
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask
from when2ask_manip.mediator.tasks.minigrid.translator import expert_plan


@dataclass
class RuleAnswer:
    option: str

    def to_dict(self) -> dict:
        return {"option": self.option, "latency_s": 0.0}


class RulePlanner:
    """The expert rule as a planner (a stand-in for the LLM in tests of the MDP's logic)."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, facts, current, skills):
        self.calls += 1
        answer = expert_plan(facts)
        assert answer in skills
        return RuleAnswer(answer)


def _env(room="simple-door-key", **kw):
    planner = RulePlanner()
    kw = {"option_status": True, **kw}  # as TrainTaskConfig trains
    return TaskMediatorEnv(MiniGridTask(room), planner, TaskMediatorConfig(**kw)), planner


def test_check_env():
    env, _ = _env()
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=10_000)
    assert obs["frames"].shape == (5 * 4, 10, 10) and obs["option"].shape == (20,)
    assert obs["status"].shape == (2,)


def test_first_step_asks_and_repeats_cost_the_penalty():
    env, planner = _env(penalty=0.25)
    obs, info = env.reset(seed=10_000)
    first = expert_plan(env.task.facts(env.env))
    _, reward, *_, info = env.step(NOT_ASK)  # no option yet: the mediator must ask
    assert info["asked"] and info["interactions"] == 1 and planner.calls == 1
    assert info["option"] == first and reward == 0.0
    repeats = 0
    for _ in range(5):
        before, answer = info["option"], expert_plan(env.task.facts(env.env))
        _, reward, terminated, _, info = env.step(ASK)
        if answer == before:  # the same answer: eq. 1's penalty, no switch
            repeats += 1
            assert reward == pytest.approx(-0.25) and info["option"] == before
        if terminated:
            break
    assert repeats >= 1
    _, reward, *_, info = env.step(NOT_ASK)
    assert not info["asked"] and reward >= 0.0


def test_hardcoded_asks_only_at_terminations_and_always_every_step():
    for policy, room in ((HardCodedMediator(), "key-in-box"), (AlwaysMediator(), "key-in-box")):
        env, planner = _env(room)
        obs, info = env.reset(seed=10_003)
        over, asks_ok = False, True
        while not over:
            prev_done, prev_option = info["option_done"], info["option"]
            action = policy.act(obs, info)
            obs, _, terminated, truncated, info = env.step(action)
            if policy.name == "hardcoded":
                asks_ok &= info["asked"] == (prev_option is None or prev_done)
            over = terminated or truncated
        record = env.record(info, terminated)
        assert asks_ok
        if policy.name == "always":
            assert record["interactions"] == record["steps"]
        assert record["end"] in ("success", "timeout episode")


def test_reset_without_seed_draws_training_seeds():
    env, _ = _env()
    env.reset(seed=3)
    drawn = set()
    for _ in range(5):
        env.reset()
        drawn.add(env.seed_used)
    assert drawn <= set(env.task.train_seeds) and len(drawn) > 1


def test_bad_actions_and_answers_are_named():
    env, _ = _env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 2"):
        env.step(2)
    bad = TaskMediatorEnv(MiniGridTask("simple-door-key"), lambda f, c, s: RuleAnswer("fly"))
    bad.reset(seed=0)
    with pytest.raises(ValueError, match="answered 'fly'"):
        bad.step(ASK)
    with pytest.raises(ValueError, match="frames=0"):
        TaskMediatorConfig(frames=0)


def test_frames_stack_oldest_first():
    env, _ = _env(frames=3)
    obs, _ = env.reset(seed=10_001)
    first = obs["frames"][-4:].copy()
    for _ in range(3):
        obs, *_ = env.step(NOT_ASK)
    # the newest frame is the env's current observation; the oldest is two steps back
    np.testing.assert_array_equal(obs["frames"][-4:], env.task.frame(env.env, env.env.gen_obs()))
    assert obs["frames"].shape[0] == 12
    assert first.shape == (4, 10, 10)


def test_keep_unless_changed_and_the_forced_mark_follow_the_one_ask_rule():
    """MiniGrid under asks at termination, keep_unless_changed and mark_forced: where
    obs["forced"] is 1 the step asks (or keeps) whatever the action; elsewhere the action
    decides, and that happens only where the facts just changed."""
    env, _ = _env("colored-door-key", ask_on_termination=True, keep_unless_changed=True,
                  mark_forced=True)
    check_env(env, skip_render_check=True)
    rng = np.random.default_rng(1)
    free = forced = 0
    for seed in (10000, 10001, 10002):
        obs, info = env.reset(seed=seed)
        done = False
        while not done:
            action = int(rng.integers(2))
            before, must_ask = obs["forced"][0], info["option"] is None or info["option_done"]
            changed = info["facts_changed"]
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
            if before:
                assert info["asked"] == must_ask
                forced += 1
            else:
                assert changed and info["asked"] == (action == ASK)
                free += 1
    assert free > 0 and forced > free  # most steps are forced


def test_fact_input_reads_the_facts_now_and_at_the_last_ask():
    """fact_input: obs["facts"] is the translator's facts now and at the last ask, each a
    multi-hot over the task's vocabulary (which every fact the translator writes is in); a
    task without a vocabulary refuses it; the grid network reads the facts."""
    import torch

    from when2ask_manip.mediator.frame_policy import GridAskingFeatures
    from when2ask_manip.mediator.protocol import fact_multi_hot
    from when2ask_manip.mediator.tasks.minigrid.translator import FACT_VOCABULARY

    env, _ = _env("key-in-box", fact_input=True)
    check_env(env, skip_render_check=True)
    n = len(FACT_VOCABULARY)
    obs, info = env.reset(seed=10_003)
    assert obs["facts"].shape == (2 * n,) and not obs["facts"][n:].any()  # no ask yet
    seen_change, before = False, fact_multi_hot(FACT_VOCABULARY, info["facts"])
    for _ in range(60):
        obs, _, term, trunc, info = env.step(NOT_ASK)  # asks only where forced
        assert set(info["facts"]) <= set(FACT_VOCABULARY)
        now = fact_multi_hot(FACT_VOCABULARY, info["facts"])
        np.testing.assert_array_equal(obs["facts"][:n], now)
        if info["asked"]:
            asked_facts = before  # an ask reads the facts of the state it was taken in
        before = now
        seen_change |= not np.array_equal(obs["facts"][n:], now)
        np.testing.assert_array_equal(obs["facts"][n:], asked_facts)
        if term or trunc:
            break
    assert seen_change, "the facts never moved away from those of the last ask"
    space = env.observation_space
    features = GridAskingFeatures(space)
    batch = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
    assert features(batch).shape == (1, 128) and "facts" in features.vector_keys

    @dataclass
    class NoVocabulary(MiniGridTask):
        fact_vocabulary: tuple[str, ...] = ()

    with pytest.raises(ValueError, match="fact_input=True is not allowed for task"):
        TaskMediatorEnv(NoVocabulary("key-in-box"), RulePlanner(),
                        TaskMediatorConfig(fact_input=True))


def test_the_record_splits_the_asks_by_kind():
    """Each ask counts once, as forced or free (could the policy have kept?) and as a repeat
    of the running option or a new one: Always's free asks are the ones a keep could have
    saved; Hard-coded has none."""
    from when2ask_manip.mediator.evaluate import run_episode

    for policy, free in ((AlwaysMediator(), True), (HardCodedMediator(), False)):
        env, _ = _env("key-in-box", ask_on_termination=True)
        record = run_episode(env, policy, seed=10_001)
        kinds = record["asks"]
        assert sum(kinds.values()) == record["interactions"] > 0
        assert kinds["forced_new"] >= 1  # the first ask: no option runs yet
        assert (kinds["free_repeat"] + kinds["free_new"] > 0) == free
