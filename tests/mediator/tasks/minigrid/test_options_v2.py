"""MiniGrid's options, version 2: Explore goes round what blocks the paper's sweep, a key put
down is not put down beside a seen door; version 1 stays as Table 1 was measured."""

from __future__ import annotations

import pytest

from when2ask_manip.mediator.tasks.minigrid.options import GridSkill, room_seen
from when2ask_manip.mediator.tasks.minigrid.task import MiniGridTask, shipped_grid_policy
from when2ask_manip.minigrid.names import ROOMS, TASK_NAMES, parse_task_name, task_name
from when2ask_manip.minigrid.rooms import MAX_STEPS, TEST_SEEDS, LockedRoomEnv


def _explore(room: str, seed: int, version: int) -> int | None:
    """Steps Explore takes to see the whole room from the episode's start (None: not within
    the episode's limit)."""
    env = LockedRoomEnv(room)
    env.reset(seed=seed)
    skill = GridSkill("explore", version)
    skill.start(env)
    for t in range(MAX_STEPS):
        env.step(skill.act(env))
        if room_seen(env):
            return t + 1
    return None


@pytest.mark.parametrize("room", ROOMS)
def test_explore_v2_sees_the_room_where_the_sweep_stalls(room):
    seeds = TEST_SEEDS[:30]
    v1 = [_explore(room, s, 1) for s in seeds]
    v2 = [_explore(room, s, 2) for s in seeds]
    assert sum(n is None for n in v2) <= 1, v2
    # the seeds where the paper's sweep stalls (an object in its lane) are seen by version 2
    stalled = [s for s, n in zip(seeds, v1, strict=True) if n is None]
    assert all(_explore(room, s, 2) is not None for s in stalled[:3])


def test_the_sweep_stalls_behind_a_key_that_v2_goes_round():
    """Test seed 10005 of ColoredDoorKey: a key north of the west wall's lane."""
    assert _explore("colored-door-key", 10005, 1) is None
    assert _explore("colored-door-key", 10005, 2) is not None


def test_v2_puts_a_wrong_key_down_away_from_the_door():
    """ColoredDoorKey test starts with the room seen, the wrong key held and the agent two
    cells in from the door, facing it: version 1 puts the key down on the door's only way in,
    version 2 turns and puts it down elsewhere."""
    checked = 0
    for seed in TEST_SEEDS[:40]:
        drops = {}
        for version in (1, 2):
            env = _holding_the_wrong_key_facing_the_door(seed)
            if env is None:
                break
            skill = GridSkill(f"pick up the {env.door.color} key", version)
            skill.start(env)
            for _ in range(8):
                action = skill.act(env)
                if action == 4:  # DROP: where it lands
                    drops[version] = tuple(int(v) for v in env.front_pos)
                    break
                env.step(action)
        if len(drops) < 2:
            continue
        inside = _inside(env)
        assert drops[1] == inside  # beside the door
        assert drops[2] != inside and abs(drops[2][0] - env.door_pos[0]) + \
            abs(drops[2][1] - env.door_pos[1]) > 1
        checked += 1
    assert checked >= 20


def _inside(env) -> tuple[int, int]:
    """The door's one neighbour inside the room."""
    (x, y), (w, h) = env.door_pos, env.room_size
    dx, dy = (-1, 0) if x == w - 1 else (1, 0) if x == 0 else (0, -1) if y == h - 1 else (0, 1)
    return x + dx, y + dy


def _holding_the_wrong_key_facing_the_door(seed: int):
    env = LockedRoomEnv("colored-door-key")
    env.reset(seed=seed)
    n1 = _inside(env)
    step = (n1[0] - env.door_pos[0], n1[1] - env.door_pos[1])
    n2 = (n1[0] + step[0], n1[1] + step[1])
    if env.grid.get(*n1) is not None or env.grid.get(*n2) is not None:
        return None
    wrong = next(k for k in _keys(env) if k.color != env.door.color)
    env.grid.set(*wrong.cur_pos, None)
    env.carrying, wrong.cur_pos = wrong, None
    env.agent_pos = n2
    env.agent_dir = [(1, 0), (0, 1), (-1, 0), (0, -1)].index((-step[0], -step[1]))
    env.memory[..., :3] = env.grid.encode()  # the whole room seen
    return env


def _keys(env):
    return [o for o in env.grid.grid if o is not None and o.type == "key"]


def test_versioned_task_names():
    for room in ROOMS:
        assert parse_task_name(task_name(room)) == (room, 1)
        assert parse_task_name(task_name(room, 2)) == (room, 2)
        assert task_name(room, 2) in TASK_NAMES
    task = MiniGridTask.from_name("minigrid-key-in-box-v2")
    assert task.options_version == 2 and task.make_skill("explore").version == 2
    assert shipped_grid_policy("key-in-box", 2).name == "key-in-box-v2.pt"
    with pytest.raises(ValueError, match="options_version=3 is not allowed"):
        MiniGridTask("key-in-box", options_version=3)
    with pytest.raises(ValueError, match="options version 0 is not allowed"):
        GridSkill("explore", 0)
    with pytest.raises(ValueError, match="'minigrid-key-in-box-v9' is not a MiniGrid task"):
        MiniGridTask.from_name("minigrid-key-in-box-v9")
