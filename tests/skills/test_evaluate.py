"""Skill evaluation: seeded episodes, the report's fields, hand-off starts."""

from __future__ import annotations

import pytest

from when2ask_manip.skills.evaluate import evaluate_skill


def test_scripted_navigate_from_handoff_starts_is_reported():
    report = evaluate_skill("navigate", "scripted", 2, seed=3, depth_size=64,
                            nav_handoff_prob=1.0)
    assert report["nav_handoff_prob"] == 1.0 and report["n"] == 2
    table, sink = report["episodes"]
    assert [e["seed"] for e in report["episodes"]] == [3, 4]
    assert sink["option"] == "Navigate(sink)" and sink["success"]  # after Pick, holding it
    # After Place the apple is in the basin: Navigate(table)'s target (the apple, sensed) is
    # not at the table, so the expert's stop there is not a success by the sensed test.
    assert table["option"] == "Navigate(table)" and not table["success"]
    assert not table["timeout"]


def test_bad_handoff_prob_is_named():
    with pytest.raises(ValueError, match="nav_handoff_prob=2.0"):
        evaluate_skill("navigate", "scripted", 1, nav_handoff_prob=2.0)


def test_records_are_the_same_whatever_num_envs():
    one = evaluate_skill("pick", "random", 3, seed=9, depth_size=32, num_envs=1, workers=0)
    three = evaluate_skill("pick", "random", 3, seed=9, depth_size=32, num_envs=3, workers=2)
    assert one["episodes"] == three["episodes"] and three["engine"]["num_envs"] == 3
    assert [e["seed"] for e in one["episodes"]] == [9, 10, 11]
    # the one episode schedule (engine.episode_schedule): episode k on test spec (seed + k) mod 100
    assert [e["spec_index"] for e in one["episodes"]] == [9, 10, 11]


def test_episodes_run_on_the_schedules_specs_past_the_splits_end():
    report = evaluate_skill("place", "random", 2, seed=99, depth_size=32, num_envs=2, workers=0)
    assert [(e["seed"], e["spec_index"]) for e in report["episodes"]] == [(99, 99), (100, 0)]


@pytest.mark.parametrize("field,value", [("num_envs", 0), ("workers", -1), ("seed", -1),
                                         ("threads", -2), ("episodes", 0)])
def test_bad_sizes_are_named(field, value):
    kwargs = {"episodes": 1, field: value}
    with pytest.raises(ValueError, match=f"{field}={value}"):
        evaluate_skill("pick", "random", **kwargs)


def test_a_render_the_skill_cannot_read_names_both_sizes():
    from when2ask_manip.skills.actor import shipped_skill_checkpoint

    with pytest.raises(ValueError, match=r"depth_size=48 .*reads 32x32.*trained on 128x128"):
        evaluate_skill("navigate", shipped_skill_checkpoint("navigate"), 1, depth_size=48)


@pytest.mark.slow
def test_shipped_navigate_reads_64_and_128_renders_alike():
    """The render size is the host's choice among multiples of the policy's input (32): the
    shipped Navigate, trained on 128x128 renders, succeeds about as often on 64x64 ones
    (measured: 15 of the same 20 test episodes at both)."""
    from when2ask_manip.skills.actor import shipped_skill_checkpoint

    path = shipped_skill_checkpoint("navigate")
    hits = {s: sum(e["success"] for e in evaluate_skill("navigate", path, 10, seed=0,
                                                         depth_size=s)["episodes"])
            for s in (64, 128)}
    assert abs(hits[64] - hits[128]) <= 2, hits


def test_the_stop_gate_ends_navigate_table_with_the_apple_in_hand_at_once():
    """Episode seed 22 starts Navigate(table) holding the apple: its sensed target is in the
    gripper, so the gated learned Navigate stops on its first step, and that is a success."""
    from when2ask_manip.skills.actor import shipped_skill_checkpoint
    from when2ask_manip.skills.skill_env import SkillEnv, SkillEnvConfig

    env = SkillEnv(SkillEnvConfig(skill="navigate", split="test", depth_size=64))
    try:
        obs, info = env.reset(seed=22, options={"spec_index": 22})  # episode 0 of seed 22
    finally:
        env.close()
    assert info["option"] == "Navigate(table)" and obs["sensors"][10] > 0.5
    report = evaluate_skill("navigate", shipped_skill_checkpoint("navigate"), 1, seed=22,
                            depth_size=64, num_envs=1, workers=0)
    assert report["nav_stop_gate"] == "halt"
    assert report["episodes"][0]["success"] and report["episodes"][0]["steps"] == 1
