"""Navigate's sensed success test and stop gates, and Pick's grip gates."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip.env import PickPlaceEnv
from when2ask_manip.options import Option
from when2ask_manip.skills.navigate import (
    NAV_GATE_MARGIN,
    NAV_HALT_SPEED,
    NAV_MAX_BEARING,
    NAV_MAX_DISTANCE,
    navigate_gate,
    navigate_succeeded,
)
from when2ask_manip.skills.pick import pick_grip_gate
from when2ask_manip.task import sensor_vector


def _sensors(option: Option, dist: float, bearing: float) -> np.ndarray:
    s = np.zeros(24, np.float32)
    s[17:21] = 5.0, 2.0, 5.0, 2.0  # the other target: far and to the side
    i = 17 if option is Option.NAVIGATE_TABLE else 19
    s[i:i + 2] = dist, bearing
    return s


@pytest.mark.parametrize("option", [Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK])
@pytest.mark.parametrize("dist_share, bearing_share, stop, ok", [
    (0.8, 0.0, True, True),  # near, straight ahead, stopped
    (0.8, 0.9, True, True),  # near, facing it within the tolerance
    (0.8, -0.9, True, True),
    (1.05, 0.0, True, False),  # just too far
    (0.8, 1.1, True, False),  # near but not facing it
    (0.8, -1.1, True, False),
    (0.8, 0.0, False, False),  # in place but no stop
])
def test_success_on_hand_made_sensors(option, dist_share, bearing_share, stop, ok):
    s = _sensors(option, dist_share * NAV_MAX_DISTANCE[option], bearing_share * NAV_MAX_BEARING)
    assert navigate_succeeded(option, s, stop) is ok


def test_the_other_target_does_not_count():
    s = _sensors(Option.NAVIGATE_TABLE, 0.5, 0.0)  # at the apple, navigating to the sink
    assert navigate_succeeded(Option.NAVIGATE_TABLE, s)
    assert not navigate_succeeded(Option.NAVIGATE_SINK, s)


def test_not_a_navigate_option_is_named():
    with pytest.raises(ValueError, match="not a Navigate option"):
        navigate_succeeded(Option.PICK, np.zeros(24))


@pytest.mark.parametrize("option", [Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK])
@pytest.mark.parametrize("dist_off, bearing_off, ok", [
    (-0.1, -0.1, True),  # well inside both limits
    (-2 * NAV_GATE_MARGIN, -2 * NAV_GATE_MARGIN, True),
    (-NAV_GATE_MARGIN / 2, -0.1, False),  # inside the test, not inside its margin
    (-0.1, -NAV_GATE_MARGIN / 2, False),
    (0.05, -0.1, False),  # outside the test
])
def test_the_stop_gate_holds_only_a_margin_inside_the_test(option, dist_off, bearing_off, ok):
    for sign in (1.0, -1.0):
        s = _sensors(option, NAV_MAX_DISTANCE[option] + dist_off,
                     sign * (NAV_MAX_BEARING + bearing_off))
        assert navigate_succeeded(option, s, margin=NAV_GATE_MARGIN) is ok
        if ok:  # whatever the gate passes, the success test passes on a stop there
            assert navigate_succeeded(option, s)
    with pytest.raises(ValueError, match="not a Navigate option"):
        navigate_succeeded(Option.PLACE, s, margin=NAV_GATE_MARGIN)


@pytest.mark.parametrize("option", [Option.NAVIGATE_TABLE, Option.NAVIGATE_SINK])
def test_in_the_scene_the_approach_pose_passes_and_poses_off_it_fail(option):
    env = PickPlaceEnv(split="test", use_depth=False)
    try:
        env.reset(seed=0, options={"spec_index": 3})
        spec = env.episode_spec
        goal = spec.table_approach() if option is Option.NAVIGATE_TABLE else spec.sink_approach()
        back = -np.array([np.cos(goal[2]), np.sin(goal[2]), 0.0])
        cases = [(np.zeros(3), True), (0.1 * back, True), (0.35 * back, False),
                 (np.array([0.0, 0.0, 0.5]), False), (np.array([0.0, 0.0, -0.5]), False)]
        for offset, ok in cases:
            obs = env.teleport_base(goal + offset)
            assert navigate_succeeded(option, obs["sensors"]) is ok, offset
    finally:
        env.close()


def test_the_in_hand_gate_is_navigate_table_holding_the_apple_alone():
    near = _sensors(Option.NAVIGATE_TABLE, 0.4, 0.0)  # the apple near and ahead
    held = near.copy()
    held[10] = 1.0  # ... because it is in the gripper
    assert not navigate_gate("in_hand", Option.NAVIGATE_TABLE, near)  # on the table: no gate
    assert navigate_gate("in_hand", Option.NAVIGATE_TABLE, held)
    assert navigate_gate("sensed", Option.NAVIGATE_TABLE, near)
    sink = _sensors(Option.NAVIGATE_SINK, 0.4, 0.0)
    sink[10] = 1.0
    assert not navigate_gate("in_hand", Option.NAVIGATE_SINK, sink)  # the basin is never held
    assert navigate_gate("sensed", Option.NAVIGATE_SINK, sink)
    assert not any(navigate_gate("none", o, s) for o, s in
                   ((Option.NAVIGATE_TABLE, held), (Option.NAVIGATE_SINK, sink)))
    with pytest.raises(ValueError, match="nav_stop_gate='all'"):
        navigate_gate("all", Option.NAVIGATE_TABLE, held)


def test_the_halt_gate_needs_the_goal_and_a_base_commanded_still():
    near = _sensors(Option.NAVIGATE_SINK, 0.5, 0.1)
    far = _sensors(Option.NAVIGATE_SINK, 2.0, 0.1)
    still, slow = np.zeros(3), np.array([0.0, 0.5 * NAV_HALT_SPEED, -0.5 * NAV_HALT_SPEED])
    moving = np.array([0.0, 0.0, 2 * NAV_HALT_SPEED])  # turning on the spot
    assert navigate_gate("halt", Option.NAVIGATE_SINK, near, still)
    assert navigate_gate("halt", Option.NAVIGATE_SINK, near, slow)
    assert not navigate_gate("halt", Option.NAVIGATE_SINK, near, moving)
    assert not navigate_gate("halt", Option.NAVIGATE_SINK, far, still)  # not at the goal
    held = _sensors(Option.NAVIGATE_TABLE, 0.4, 0.0)
    held[10] = 1.0
    assert navigate_gate("halt", Option.NAVIGATE_TABLE, held, moving)  # in hand: at once
    with pytest.raises(ValueError, match="base command"):
        navigate_gate("halt", Option.NAVIGATE_SINK, near)


def test_the_grip_gates_close_on_holding_and_auto_also_within_the_grasp_radius():
    from when2ask_manip.sim import GRASP_RADIUS


    far, near, held = np.zeros(24), np.zeros(24), np.zeros(24)
    far[11:14] = 0.0, 0.0, -0.1
    near[11:14] = 0.0, 0.6 * GRASP_RADIUS, -0.6 * GRASP_RADIUS  # 0.85 of the radius
    held[[10, 13]] = 1.0, -0.01
    assert [pick_grip_gate("hold", s) for s in (far, near, held)] == [False, False, True]
    assert [pick_grip_gate("auto", s) for s in (far, near, held)] == [False, True, True]
    assert not any(pick_grip_gate("none", s) for s in (far, near, held))
    with pytest.raises(ValueError, match="pick_grip_gate='grab'"):
        pick_grip_gate("grab", near)


def test_in_the_scene_the_auto_gate_senses_the_grasp_assists_own_distance():
    """Sensors 11-13 are the apple's offset from the grip site, so "auto" closes exactly
    where a closed grip would hold the apple: checked with the apple moved into the grip."""
    env = PickPlaceEnv(depth_size=64, split="test")
    try:
        env.reset(seed=4)
        sim = env.sim
        s0, sens0 = env.privileged_state(), sensor_vector(env.sim)
        assert not s0.apple_in_grasp_zone and not pick_grip_gate("auto", sens0)
        sim.put_apple_in_gripper()
        sim._release()  # in the fingers' reach, not held: the assist would attach on "close"
        s1, sens1 = env.privileged_state(), sensor_vector(env.sim)
        assert s1.apple_in_grasp_zone and not s1.holding
        assert pick_grip_gate("auto", sens1) and not pick_grip_gate("hold", sens1)
        np.testing.assert_allclose(np.linalg.norm(sens1[11:14]),
                                   np.linalg.norm(s1.apple_pos - s1.ee_pos), atol=1e-5)
    finally:
        env.close()


# ---------------------------------------------------------------- habitat-lab's NavToObjSuccess
def _habitat_state():
    """A real state of a test spec whose standing point at the table has free floor 1.6 m
    straight back (so that the geodesic distance there is the straight one)."""
    from dataclasses import replace

    from when2ask_manip.specs import load_specs

    for spec in load_specs("test"):
        standing = spec.table_approach()
        plan = spec.floor_plan()
        if all(plan.is_free(standing[:2] - [d, 0.0]) for d in np.arange(0.1, 1.7, 0.1)):
            break
    env = PickPlaceEnv(split="test", spec_index=spec.index, depth_size=16)
    env.reset(seed=0)
    state = env.privileged_state()
    env.close()
    return lambda pose: replace(state, base_pose=np.asarray(pose, float)), standing


@pytest.fixture(scope="module")
def habitat_state():
    return _habitat_state()


@pytest.mark.parametrize("back, turn, stop, ok", [
    (0.0, 0.0, True, True),  # at the standing point, facing the apple
    (1.4, 0.0, True, True),  # 1.4 m back: inside habitat's 1.5 m
    (1.6, 0.0, True, False),  # outside it
    (1.0, 0.35, True, False),  # near, but turned away past 0.2618 rad
    (0.5, 0.0, False, False),  # must_call_stop
])
def test_habitat_nav_to_obj_success(habitat_state, back, turn, stop, ok):
    from when2ask_manip.skills.navigate import nav_to_obj_measures, nav_to_obj_succeeded

    make, standing = habitat_state
    spec_apple = make(standing).spec.apple_xy
    x, y = standing[0] - back, standing[1]
    heading = np.arctan2(spec_apple[1] - y, spec_apple[0] - x) + turn
    state = make((x, y, heading))
    dist, angle = nav_to_obj_measures(Option.NAVIGATE_TABLE, state)
    assert dist == pytest.approx(back, abs=0.1)
    assert angle == pytest.approx(turn, abs=1e-6)
    assert nav_to_obj_succeeded(Option.NAVIGATE_TABLE, state, stop) is ok


def test_habitat_success_is_the_targets_own(habitat_state):
    """At the table, facing the apple: Navigate(table) succeeds, Navigate(sink) does not (the
    counter's standing point is metres away); Pick is no Navigate option."""
    from when2ask_manip.skills.navigate import nav_to_obj_succeeded, navigate_success

    make, standing = habitat_state
    state = make(standing)
    assert nav_to_obj_succeeded(Option.NAVIGATE_TABLE, state)
    assert not nav_to_obj_succeeded(Option.NAVIGATE_SINK, state)
    with pytest.raises(ValueError, match="not a Navigate option"):
        nav_to_obj_succeeded(Option.PICK, state)
    with pytest.raises(ValueError, match="definitions='nearby' is not allowed"):
        navigate_success("nearby", Option.NAVIGATE_TABLE, state, np.zeros(24))
