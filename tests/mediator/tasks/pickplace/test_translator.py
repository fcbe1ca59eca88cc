"""The expert translator on real states of a scripted episode."""

from __future__ import annotations

from when2ask_manip.mediator.tasks.pickplace.rules import chain_episode, fixed_order_env
from when2ask_manip.mediator.tasks.pickplace.translator import translate
from when2ask_manip.options import Option
from when2ask_manip.planner import vocabulary as V


def test_facts_follow_the_episode():
    seen: dict[str, list[list[str]]] = {}

    def record(env, label, reward, info):
        seen.setdefault(label, []).append(translate(env.privileged_state()))

    env = fixed_order_env(split="test")
    result = chain_episode(env, seed=2, spec_index=2, on_step=record)
    env.close()
    assert result["stage3"]
    known = set(V.FACTS)
    assert all(set(f) <= known for facts in seen.values() for f in facts)
    nav_table, pick = seen[Option.NAVIGATE_TABLE.value], seen[Option.PICK.value]
    place = seen[Option.PLACE.value]
    assert V.NOT_HOLDING in nav_table[0] and V.NEAR_SINK not in nav_table[-1]
    assert V.NEAR_TABLE in nav_table[-1] and V.APPLE_IN_REACH in pick[0]
    assert V.HOLDING in pick[-1] and V.APPLE_IN_REACH not in pick[-1]
    assert V.NEAR_SINK in seen[Option.NAVIGATE_SINK.value][-1]
    assert V.APPLE_IN_SINK in place[-1] and V.NOT_HOLDING in place[-1]
    # The facts at each hand-off make the ground-truth planner choose the next option.
    assert V.correct_option(nav_table[-1]) is Option.PICK
    assert V.correct_option(pick[-1]) is Option.NAVIGATE_SINK
    assert V.correct_option(seen[Option.NAVIGATE_SINK.value][-1]) is Option.PLACE


def test_apple_in_reach_on_hand_made_poses(physics_env):
    """In reach: 0.3-0.85 m from the apple (Navigate(table)'s distance) and within 0.6 rad of
    straight ahead (wider than Navigate's 0.25 rad: docs/when2ask_learned.md, section 2)."""
    import dataclasses

    import numpy as np

    physics_env.reset(seed=0, options={"spec_index": 0})
    state = physics_env.privileged_state()

    def at(distance: float, bearing: float) -> list[str]:
        away = 1.3  # heading from the apple to the base, any direction off the table works
        apple = state.apple_pos[:2]
        base = apple + distance * np.array([np.cos(away), np.sin(away)])
        yaw = away + np.pi - bearing  # the apple seen at `bearing` from straight ahead
        return translate(dataclasses.replace(state, base_pose=np.array([*base, yaw])))

    assert V.APPLE_IN_REACH in at(0.6, 0.0) and V.APPLE_IN_REACH in at(0.6, -0.55)
    assert V.APPLE_IN_REACH not in at(0.6, 0.7) and V.APPLE_IN_REACH not in at(0.6, -0.7)
    assert V.APPLE_IN_REACH not in at(0.9, 0.0) and V.APPLE_IN_REACH not in at(0.2, 0.0)


def test_habitat_facts_hand_over_where_habitats_pick_and_place_start(physics_env):
    """Under habitat-lab's definitions Pick and Place start up to 2 m from their object: "in
    reach" (said from beside the table) and "near the sink" hold there, and only there."""
    import dataclasses

    import numpy as np

    physics_env.reset(seed=0, options={"spec_index": 0})
    state = physics_env.privileged_state()

    def at(target: np.ndarray, distance: float, bearing: float = 0.0, holding=False):
        away = 1.3 if target is state.apple_pos else 0.0  # off the table / into the room
        base = target[:2] + distance * np.array([np.cos(away), np.sin(away)])
        yaw = away + np.pi - bearing
        s = dataclasses.replace(state, base_pose=np.array([*base, yaw]), holding=holding)
        return translate(s, "habitat"), translate(s)

    habitat, benchmark = at(state.apple_pos, 1.8)
    assert V.APPLE_IN_REACH in habitat and V.NEAR_TABLE in habitat
    assert V.APPLE_IN_REACH not in benchmark
    assert V.APPLE_IN_REACH not in at(state.apple_pos, 2.2)[0]
    assert V.APPLE_IN_REACH not in at(state.apple_pos, 1.0, bearing=1.2)[0]
    habitat, benchmark = at(state.sink_center, 1.8, holding=True)
    assert V.NEAR_SINK in habitat and V.NEAR_SINK not in benchmark
    assert V.NEAR_SINK not in at(state.sink_center, 2.2, holding=True)[0]
    for facts in (habitat, benchmark):  # every list is a situation the planner knows
        assert tuple(facts) in {s.facts for s in V.consistent_situations()}
