"""Skill environments: start distributions, sub-goal rewards, success and failure, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.options import Option
from when2ask_manip.skills.pick import HOVER_HEIGHT, PickExpert, funnel_target
from when2ask_manip.skills.skill_env import NAV_POS_TOLERANCE, SkillEnv, SkillEnvConfig


@pytest.fixture(scope="module")
def envs():
    made = {s: SkillEnv(SkillEnvConfig(skill=s, depth_size=64)) for s in
            ("navigate", "pick", "place")}
    yield made
    for e in made.values():
        e.close()


def _run(env, policy, seed):
    obs, info = env.reset(seed=seed)
    total = 0.0
    while True:
        obs, r, term, trunc, info = env.step(policy(env, obs))
        total += r
        if term or trunc:
            return info, total, env._steps, trunc


def test_pick_and_place_start_near_their_sub_goal(envs):
    for skill, approach, holding in (("pick", "table_approach", False),
                                     ("place", "sink_approach", True)):
        env = envs[skill]
        for seed in range(4):
            obs, info = env.reset(seed=seed)
            s = env.env.privileged_state()
            goal = getattr(env.env.episode_spec, approach)()
            c = env.config
            assert np.linalg.norm(s.base_pose[:2] - goal[:2]) <= np.hypot(c.start_back,
                                                                          c.start_lateral)
            ahead = (s.base_pose[:2] - goal[:2]) @ [np.cos(goal[2]), np.sin(goal[2])]
            assert ahead <= 1e-9  # never pushed into the table or counter
            assert s.holding is holding and obs["sensors"][10] == float(holding)
            assert obs["depth"].shape == (64, 64, 1) and obs["option"].sum() == 1.0


def test_navigate_draws_both_targets(envs):
    env = envs["navigate"]
    options = {env.reset(seed=s)[1]["option"] for s in range(12)}
    assert options == {Option.NAVIGATE_TABLE.value, Option.NAVIGATE_SINK.value}


def test_experts_succeed_with_positive_return(envs):
    for skill, env in envs.items():
        for seed in range(2):
            info, total, steps, trunc = _run(env, lambda e, o: e.expert_action(), seed)
            assert info["success"] and not trunc, (skill, seed)
            assert total > env.config.success_bonus


def test_idle_pick_times_out_without_success(envs):
    env = envs["pick"]
    info, total, steps, trunc = _run(env, lambda e, o: np.zeros(8), 0)
    assert trunc and not info["success"] and steps == 300
    assert total < 0


def test_navigate_stop_away_from_the_goal_fails(envs):
    env = envs["navigate"]
    env.reset(seed=3)
    s = env.env.privileged_state()
    assert np.linalg.norm(s.base_pose[:2] - env.goal_pose()[:2]) > NAV_POS_TOLERANCE
    _, reward, term, trunc, info = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
    assert term and not info["success"] and reward < -0.5


def test_bad_skill_and_action_are_named():
    with pytest.raises(ValueError, match="skill='fly'"):
        SkillEnvConfig(skill="fly")


def test_wrong_action_shape(envs):
    env = envs["place"]
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(8,\)"):
        env.step(np.zeros(12))


@pytest.mark.parametrize("fraction, offset, stops", [
    (0.0, 0.05, False),  # the expert itself only stops within 3 cm
    (0.5, 0.05, True),  # inside half the success box: the label says stop
    (0.5, 0.10, False),  # in the success box but outside its inner half
])
def test_navigate_stop_labels_follow_the_label_box(fraction, offset, stops):
    env = SkillEnv(SkillEnvConfig(skill="navigate", depth_size=64,
                                  stop_label_fraction=fraction))
    try:
        env.reset(seed=1)
        env.expert_action()  # the expert plans from the start pose
        goal = env.goal_pose()
        env.env._last_obs = env.env.teleport_base(goal + np.array([offset, 0.0, 0.0]))
        label = env.expert_action()
        assert bool(label[3] > 0) is stops, label
        if stops:
            assert np.allclose(label[:3], 0.0)
    finally:
        env.close()


@pytest.mark.parametrize("seed, holding", [(22, True), (11, False)])  # test-split episodes
@pytest.mark.parametrize("in_hand", [False, True])
def test_navigate_table_stop_labels_with_the_apple_in_hand(seed, holding, in_hand):
    env = SkillEnv(SkillEnvConfig(skill="navigate", split="test", depth_size=64,
                                  stop_label_in_hand=in_hand))
    try:
        env.reset(seed=seed)
        assert env.option is Option.NAVIGATE_TABLE
        assert env.env.privileged_state().holding is holding
        label = env.expert_action()  # at the start pose, away from the table
        assert bool(label[3] > 0) is (holding and in_hand), label
    finally:
        env.close()


@pytest.mark.parametrize("field, value", [
    ("stop_label_fraction", 1.5), ("pick_teacher", "oracle"), ("nav_handoff_prob", -0.1),
    ("nav_handoff_targets", "table")])
def test_bad_label_and_start_settings_are_named(field, value):
    with pytest.raises(ValueError, match=f"{field}={value!r}"):
        SkillEnvConfig(skill="navigate", **{field: value})


def test_funnel_target_descends_as_the_gripper_lines_up():
    apple = np.array([1.0, 2.0, 0.9])
    heights = [funnel_target(apple, apple + np.array([dx, 0.0, 0.2]))[2] - apple[2]
               for dx in (0.0, 0.01, 0.015, 0.02, 0.03, 0.2)]
    assert heights[0] == heights[1] == 0.0  # lined up: straight at the apple
    assert heights[-2] == heights[-1] == pytest.approx(HOVER_HEIGHT)  # off: the hover point
    assert np.all(np.diff(heights) >= 0) and 0.0 < heights[2] < heights[3] < HOVER_HEIGHT
    assert np.allclose(funnel_target(apple, apple + 0.05)[:2], apple[:2])


def test_funnel_labels_depend_on_the_state_alone():
    """The phased expert's label at one state depends on the phase it remembers; the funnel
    teacher's does not, and the funnel teacher itself still picks the apple."""
    env = SkillEnv(SkillEnvConfig(skill="pick", depth_size=64, pick_teacher="funnel"))
    try:
        env.reset(seed=2)
        labels = {}
        for funnel in (False, True):
            for phase in ("hover", "descend"):
                expert = PickExpert(funnel=funnel)
                expert.reset(env.env)
                expert._phase = phase
                labels[funnel, phase] = expert.act(env.env._last_obs, env.env)
        assert not np.allclose(labels[False, "hover"], labels[False, "descend"])
        assert np.array_equal(labels[True, "hover"], labels[True, "descend"])
        info, total, steps, trunc = _run(env, lambda e, o: e.expert_action(), 2)
        assert info["success"] and not trunc
    finally:
        env.close()


def test_navigate_handoff_starts_where_the_chain_hands_over():
    env = SkillEnv(SkillEnvConfig(skill="navigate", depth_size=64, nav_handoff_prob=1.0))
    try:
        seen = set()
        for seed in range(6):
            obs, info = env.reset(seed=seed)
            s, spec = env.env.privileged_state(), env.env.episode_spec
            option = Option(info["option"])
            seen.add(option)
            # The option before Navigate was played by its expert: Pick at the table (apple
            # in the fingers), Place at the counter (apple in the basin), then Reset Arm.
            before = spec.table_approach() if option is Option.NAVIGATE_SINK \
                else spec.sink_approach()
            assert np.linalg.norm(s.base_pose[:2] - before[:2]) < 0.35, (seed, option)
            assert s.holding is (option is Option.NAVIGATE_SINK), (seed, option)
            assert s.in_sink is (option is Option.NAVIGATE_TABLE), (seed, option)
            assert obs["sensors"][10] == float(s.holding) and env._steps == 0
        assert seen == {Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK}
        info, total, steps, trunc = _run(env, lambda e, o: e.expert_action(), 0)
        assert info["success"] and not trunc
    finally:
        env.close()


def test_sink_only_handoff_starts_leave_navigate_table_at_its_own_start():
    """nav_handoff_targets="sink": Navigate(sink) starts after Pick, Navigate(table) as without
    hand-off starts (apple on the table), and the episodes' seeds are those of "both"."""
    both = SkillEnv(SkillEnvConfig(skill="navigate", depth_size=64, nav_handoff_prob=1.0))
    sink = SkillEnv(SkillEnvConfig(skill="navigate", depth_size=64, nav_handoff_prob=1.0,
                                   nav_handoff_targets="sink"))
    try:
        seen = set()
        for seed in range(6):
            _, info = sink.reset(seed=seed)
            _, info_both = both.reset(seed=seed)
            option = Option(info["option"])
            seen.add(option)
            assert option.value == info_both["option"]
            assert sink.env.episode_spec.index == both.env.episode_spec.index
            s = sink.env.privileged_state()
            assert not s.in_sink  # no start after Place
            if option is Option.NAVIGATE_SINK:  # Pick was played: the apple in the fingers
                assert s.holding
                np.testing.assert_allclose(s.base_pose, both.env.privileged_state().base_pose)
        assert seen == {Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK}
    finally:
        both.close()
        sink.close()


# ------------------------------------------------------------ habitat-lab's skill definitions
@pytest.fixture(scope="module")
def habitat_envs():
    made = {s: SkillEnv(SkillEnvConfig(skill=s, depth_size=32, definitions="habitat"))
            for s in ("navigate", "pick", "place")}
    yield made
    for e in made.values():
        e.close()


def test_habitat_pick_and_place_drive_the_base_and_spawn_up_to_2_m_away(habitat_envs):
    from when2ask_manip.skills.termination import HABITAT_SPAWN_MAX_DISTANCE

    for skill, holding in (("pick", False), ("place", True)):
        env = habitat_envs[skill]
        assert env.action_space.shape == (11,)  # base (3) + arm (7) + grip
        far = []
        for seed in range(6):
            env.reset(seed=seed)
            s = env.env.privileged_state()
            target = s.spec.apple_xy if skill == "pick" else s.spec.sink_xy
            d = float(np.linalg.norm(s.base_pose[:2] - target))
            assert d <= HABITAT_SPAWN_MAX_DISTANCE
            assert s.spec.floor_plan().is_free(s.base_pose[:2], margin=0.0)
            assert s.holding is holding
            far.append(d)
        # not the benchmark's start box (at most ~0.28 m from the standing point, itself
        # 0.5-0.75 m from the object): some starts are well beyond it
        assert max(far) > 1.2


@pytest.mark.parametrize("skill", ["pick", "place"])
def test_habitat_mobile_expert_drives_then_manipulates(habitat_envs, skill):
    env = habitat_envs[skill]
    info, total, steps, trunc = _run(env, lambda e, _: e.expert_action(), seed=1)
    assert info["success"] and not trunc and total > 0
    assert env._expert.driving is False  # it drove to the standing point, then used the arm


@pytest.mark.parametrize("settle", [False, True])
def test_habitat_mobile_teacher_settles_or_drives_back(settle):
    """The base pushed 0.4 m off once the arm has started, apple not yet held: the relabelling
    teacher drives back (a base label), the settling one goes on with the arm, base still."""
    from when2ask_manip.skills.experts import MobileExpert

    env = SkillEnv(SkillEnvConfig(skill="pick", depth_size=32, definitions="habitat"))
    try:
        obs, _ = env.reset(seed=1)
        expert = MobileExpert(Option.PICK, funnel=True, settle=settle)
        expert.reset(env.env)
        for _ in range(400):
            env.env.step(expert.act(env.env._last_obs, env.env))
            if not expert.driving:
                break
        assert not expert.driving and not env.env.privileged_state().holding
        pose = env.env.privileged_state().base_pose.copy()
        env.env.sim.set_base_pose(pose + np.array([0.4, 0.0, 0.0]))
        label = expert.act(env.env._last_obs, env.env)
        assert expert.driving is not settle
        assert (np.abs(label[:3]).max() > 0) is not settle  # base dims: forward, lateral, yaw
    finally:
        env.close()


def test_habitat_navigate_stops_where_nav_to_obj_success_first_holds(habitat_envs):
    from when2ask_manip.skills.navigate import (
        HABITAT_STOP_MARGIN,
        nav_to_obj_measures,
        nav_to_obj_succeeded,
    )

    env = habitat_envs["navigate"]
    for seed in range(3):
        env.reset(seed=seed)
        while True:
            before = env.env.privileged_state()
            a = env.expert_action()
            stop = a[-1] > 0
            # the label stops exactly where habitat's test holds with its margin
            assert stop == nav_to_obj_succeeded(env.option, before, margin=HABITAT_STOP_MARGIN)
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        assert info["success"] and stop
        dist, _ = nav_to_obj_measures(env.option, env.env.privileged_state())
        assert dist < 1.5



def test_habitat_stop_labels_inside_a_share_of_the_limits():
    from when2ask_manip.skills.navigate import HABITAT_NAV_SUCCESS_DISTANCE, nav_to_obj_measures

    env = SkillEnv(SkillEnvConfig(skill="navigate", depth_size=32, definitions="habitat",
                                  stop_label_fraction=0.6))
    for seed in range(2):
        env.reset(seed=seed)
        while True:
            a = env.expert_action()
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        dist, _ = nav_to_obj_measures(env.option, env.env.privileged_state())
        assert info["success"] and dist < 0.6 * HABITAT_NAV_SUCCESS_DISTANCE
    env.close()
