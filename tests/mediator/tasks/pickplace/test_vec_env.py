"""The rollout engine: MediatorEnv's contract step for step, seeded records whatever N is,
the learned actor batched, faults and bad sizes.

The planner is the ground-truth rule (the engine's own logic is under test; the real LLM runs
through the engine in test_evaluate.py)."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.engine import episode_schedule
from when2ask_manip.mediator.baselines import HardCodedMediator, RandomMediator
from when2ask_manip.mediator.evaluate import evaluate
from when2ask_manip.mediator.tasks.pickplace.env import MediatorConfig, MediatorEnv
from when2ask_manip.mediator.tasks.pickplace.rules import rule_planner
from when2ask_manip.mediator.tasks.pickplace.vec_env import EngineConfig, VecMediatorEnv
from when2ask_manip.skills.actor import make_actor
from when2ask_manip.skills.onnx_forward import onnxruntime_available
from when2ask_manip.worker_pool import WorkerError

SMALL = MediatorConfig(split="test", depth_size=32, max_episode_steps=120)


def _same_info(a: dict, b: dict) -> bool:
    keys = set(a) | set(b)
    keys -= {"terminal_observation", "episode_record", "TimeLimit.truncated"}
    return all(a.get(k) == b.get(k) for k in keys)


@pytest.mark.parametrize("keep_unless_changed", [False, True])
def test_scripted_episode_is_step_for_step_mediator_envs(keep_unless_changed):
    """Env 0 of the engine (2 envs in 2 workers) against MediatorEnv, same seed and actions
    (with keep_unless_changed, both ignore the same asks, and mark the same steps forced)."""
    from dataclasses import replace

    config = replace(SMALL, keep_unless_changed=keep_unless_changed,
                     mark_forced=keep_unless_changed)
    rng = np.random.default_rng(0)
    actions = rng.random(200) < 0.3  # asks at random: switches, penalties, Reset Arm
    single = MediatorEnv(rule_planner, config)
    venv = VecMediatorEnv(rule_planner, config, engine=EngineConfig(num_envs=2, workers=2),
                          seed=11)
    try:
        obs_a, _ = single.reset(seed=11)
        obs_b = venv.reset()
        for key in obs_a:
            assert np.array_equal(obs_a[key], obs_b[key][0])
        for t, ask in enumerate(actions):
            obs_a, r_a, term, trunc, info_a = single.step(int(ask))
            obs_b, r_b, dones, infos = venv.step(np.array([int(ask), 0]))
            final = infos[0].get("terminal_observation", {k: v[0] for k, v in obs_b.items()})
            for key in obs_a:
                assert np.array_equal(obs_a[key], final[key]), (t, key)
            assert r_a == pytest.approx(r_b[0]) and _same_info(info_a, infos[0]), t
            assert bool(term or trunc) == bool(dones[0]), t
            if dones[0]:
                assert infos[0]["episode_record"]["seed"] == 11
                break
        else:
            pytest.fail("the episode did not end within its 120-step horizon")
    finally:
        single.close()
        venv.close()


def _records(policy, n: int, workers: int, actor: str = "scripted", episodes: int = 3,
             groups: int = 1, skill_forward: str = "torch") -> list:
    venv = VecMediatorEnv(rule_planner, SMALL, actor=actor,
                          engine=EngineConfig(num_envs=n, workers=workers, groups=groups,
                                              skill_forward=skill_forward))
    try:
        records = evaluate(venv, policy, episodes, seed=4)["episodes"]
    finally:
        venv.close()
    return [{k: v for k, v in r.items() if not k.endswith("wall_s")} for r in records]


def test_records_keep_their_episode_whatever_n_and_repeat():
    one = _records(RandomMediator(0.3), 1, 0)
    three = _records(RandomMediator(0.3), 3, 2)
    assert one == three  # the scripted actor: no float in the path depends on the batch
    assert [(r["seed"], r["spec_index"]) for r in one] == [
        (s, o["spec_index"]) for s, o in episode_schedule(3, 4, "test")]
    assert _records(RandomMediator(0.3), 3, 2) == three


def test_learned_actor_records_across_batch_sizes():
    """Batch 1 in this process against batch 3 in workers: the learned skills' batched
    forward may differ from batch 1 by float rounding (~1e-7); on these episodes the records
    are the same, and a second run with the same N repeats exactly."""
    alone = _records(HardCodedMediator(), 1, 0, actor="learned")
    batched = _records(HardCodedMediator(), 3, 2, actor="learned")
    strip = lambda rs: [{k: v for k, v in r.items() if k != "ask_hist"} for r in rs]  # noqa: E731
    assert strip(alone) == strip(batched)
    for a, b in zip(alone, batched, strict=True):
        # Counts by option step are exact; a distance on a bin edge may fall either side
        # of it under that rounding (one step of 120 did, at 0.9 m).
        for option, counts in a["ask_hist"].items():
            other = b["ask_hist"][option]
            assert {k: v for k, v in counts.items() if k.startswith("step")} == \
                {k: v for k, v in other.items() if k.startswith("step")}
            assert sum(counts["dist_n"]) == sum(other["dist_n"])
            assert sum(abs(x - y) for x, y in zip(counts["dist_n"], other["dist_n"],
                                                  strict=True)) <= 4
    assert _records(HardCodedMediator(), 3, 2, actor="learned") == batched


def test_lane_groups_step_the_same_episodes():
    """engine.groups 2 (one group's skill forward while the workers step the other's)
    against one group: the scripted actor's records exactly; the learned actor's too on
    these episodes (its forwards run over half the lanes, the rounding of test above)."""
    assert _records(RandomMediator(0.3), 4, 2, groups=2) == _records(RandomMediator(0.3), 4, 2)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "ask_hist"} for r in rs]  # noqa: E731
    assert strip(_records(HardCodedMediator(), 4, 2, actor="learned", groups=2)) == \
        strip(_records(HardCodedMediator(), 4, 2, actor="learned"))


@pytest.mark.skipif(not onnxruntime_available(), reason="pip install -e '.[onnx]'")
def test_the_onnxruntime_skill_forward_steps_the_same_episodes():
    """engine.skill_forward "onnxruntime" against torch: the learned actor's records on these
    episodes (its actions differ by ~1e-6, the rounding of the batch-size test above)."""
    strip = lambda rs: [{k: v for k, v in r.items() if k != "ask_hist"} for r in rs]  # noqa: E731
    assert strip(_records(HardCodedMediator(), 3, 2, actor="learned",
                          skill_forward="onnxruntime")) == \
        strip(_records(HardCodedMediator(), 3, 2, actor="learned"))


def test_lane_groups_deal_each_workers_lanes_over_the_groups():
    venv = VecMediatorEnv(rule_planner, SMALL, engine=EngineConfig(num_envs=6, workers=2,
                                                                   groups=2))
    try:
        assert venv._lane_groups(list(range(6))) == [[0, 1, 3, 4], [2, 5]]  # 3 + 3 lanes
        assert venv._lane_groups([0, 1]) == [[0], [1]]  # worker 0's two lanes, one a group
        assert venv._lane_groups([4]) == [[4]]  # empty groups left out
    finally:
        venv.close()


def test_a_failing_episode_names_env_and_seed_and_nothing_hangs():
    bad = iter([(7, {"spec_index": 0}), (8, {"spec_index": 999})])
    with pytest.raises(WorkerError, match=r"env 1 \(episode seed 8\) failed in reset"):
        VecMediatorEnv(rule_planner, SMALL, engine=EngineConfig(num_envs=2, workers=2),
                       episodes=bad).reset()


@pytest.mark.parametrize("field,value", [("num_envs", 0), ("num_envs", -3), ("workers", -1),
                                         ("torch_threads", 0)])
def test_bad_engine_sizes_are_named(field, value):
    with pytest.raises(ValueError, match=f"{field}={value}"):
        EngineConfig(**{field: value})


def test_cli_rejects_bad_num_envs(capsys):
    from when2ask_manip.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--method", "hardcoded", "--num-envs", "0"])
    assert exit_info.value.code == 2
    assert "argument --num-envs: 0 is not a positive int" in capsys.readouterr().err


def test_in_process_learned_skills_match_the_engine_interface():
    actor = make_actor("learned")
    env = MediatorEnv(rule_planner, SMALL, skills=actor)
    try:
        record = evaluate(env, HardCodedMediator(), 1, seed=4)["episodes"][0]
    finally:
        env.close()
    engine = _records(HardCodedMediator(), 1, 0, actor="learned", episodes=1)[0]
    assert {k: v for k, v in record.items() if not k.endswith("wall_s")} == engine


@pytest.mark.slow
def test_sb3_ppo_trains_on_the_engine_with_the_learned_actor():
    from stable_baselines3 import PPO

    from when2ask_manip.mediator.policy import POLICY_KWARGS

    venv = VecMediatorEnv(rule_planner, SMALL, actor="learned",
                          engine=EngineConfig(num_envs=4, workers=2))
    try:
        model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=64, n_epochs=1,
                    policy_kwargs=POLICY_KWARGS, device="cpu", seed=0, verbose=0)
        model.learn(total_timesteps=512)
        assert model.num_timesteps >= 512
        assert len(venv.records) >= 1  # 120-step horizon: episodes ended and were recorded
    finally:
        venv.close()


def test_asking_policy_frames_are_block_averaged_from_the_skills_render():
    config = MediatorConfig(split="test", depth_size=16, render_size=32, max_episode_steps=50)
    env = MediatorEnv(rule_planner, config)
    venv = VecMediatorEnv(rule_planner, config, engine=EngineConfig(num_envs=1, workers=0),
                          seed=5)
    try:
        obs, _ = env.reset(seed=5)
        frame = env.core.actor_obs()["depth"][..., 0]  # (32, 32): what the skills read
        assert frame.shape == (32, 32) and obs["depth"].shape == (5, 16, 16)
        assert np.allclose(obs["depth"][-1], frame.reshape(16, 2, 16, 2).mean(axis=(1, 3)))
        assert np.array_equal(venv.reset()["depth"][0], obs["depth"])
        assert venv._tracks[0].obs["depth"].shape == (32, 32, 1)
    finally:
        env.close()
        venv.close()
    with pytest.raises(ValueError, match="render_size=48 .* multiple of depth_size=32"):
        MediatorConfig(depth_size=32, render_size=48)


def test_the_fixed_order_chain_records_how_each_option_ended():
    from when2ask_manip.mediator.tasks.pickplace.rules import evaluate_chain, fixed_order_plan

    venv = VecMediatorEnv(fixed_order_plan, MediatorConfig(split="test", depth_size=32),
                          engine=EngineConfig(num_envs=1, workers=0))
    try:
        report = evaluate_chain(venv, 1, seed=0)
    finally:
        venv.close()
    record = report["per_episode"][0]
    assert report["stage3"] == 1.0 and record["end"] == "success"
    assert [(o["option"], o["end"]) for o in record["options"]] == [
        ("Navigate(table)", "done"), ("Pick(apple)", "done"), ("Navigate(sink)", "done"),
        ("Place(apple, sink)", "success")]
    assert all(o["success"] for o in record["options"])  # each reached its sub-goal
    assert sum(o["steps"] for o in record["options"]) == record["steps"]
    assert record["env_steps"] > record["steps"]  # Reset Arm steps between the options


def test_the_engine_times_its_stages():
    """What bench_rollout's stage shares read: this process's step, planner and wait times,
    and each lane's worker time with its depth render inside it."""
    venv = VecMediatorEnv(rule_planner, SMALL, engine=EngineConfig(num_envs=2, workers=2),
                          seed=3)
    try:
        venv.reset()
        for _ in range(6):
            venv.step(np.array([1, 0]))
        t = venv.timings
        assert t["steps"] == 6
        assert t["step_s"] >= t["wait_s"] + t["planner_s"] + t["forward_s"] > 0
        assert t["planner_s"] > 0  # env 0 asked at every step
        lanes = venv.pool.call_all("timings")
        assert all(lane["busy_s"] > lane["render_s"] > 0 for lane in lanes)
    finally:
        venv.close()
