"""The five MiniGrid rooms: gymnasium conventions, seeding, fog of war, the paper's layout."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import when2ask_manip  # noqa: F401  (registers the ids)
from when2ask_manip.minigrid.names import ENV_IDS, ROOMS
from when2ask_manip.minigrid.rooms import (
    MAX_ROOM,
    MIN_ROOM,
    NO_AGENT,
    TEST_SEEDS,
    TRAIN_SEEDS,
    UNSEEN,
    LockedRoomEnv,
)


@pytest.mark.parametrize("room", ROOMS)
def test_check_env_and_registered_id(room):
    env = gym.make(ENV_IDS[room])
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (MAX_ROOM, MAX_ROOM, 4) and obs.dtype == np.int8


@pytest.mark.parametrize("room", ROOMS)
def test_same_seed_same_episode(room):
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 6, 60)
    runs = []
    for _ in range(2):
        env = LockedRoomEnv(room)
        obs, _ = env.reset(seed=11)
        frames = [obs]
        for a in actions:
            frames.append(env.step(int(a))[0])
        runs.append(np.stack(frames))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_layouts_follow_the_paper():
    """Rooms 5-10 cells a side, the locked door in the wall, keys as the variant says."""
    sizes = set()
    for seed in range(40):
        for room in ROOMS:
            env = LockedRoomEnv(room)
            env.reset(seed=seed)
            w, h = env.room_size
            sizes.add(w)
            assert MIN_ROOM <= w <= MAX_ROOM and MIN_ROOM <= h <= MAX_ROOM
            x, y = env.door_pos
            assert env.door.is_locked and (x in (0, w - 1) or y in (0, h - 1))
            keys = [c for c in env.grid.grid if c is not None and c.type == "key"]
            boxes = [c for c in env.grid.grid if c is not None and c.type == "box"]
            if room == "key-in-box":
                assert not keys and len(boxes) == 1 and boxes[0].contains.color == env.door.color
            if room == "colored-door-key":
                assert len(keys) == 2 and {k.color for k in keys} >= {env.door.color}
                assert len({k.color for k in keys}) == 2
            if room == "moving-obstacle":
                assert len(env.balls) == 2
    assert sizes == set(range(MIN_ROOM, MAX_ROOM + 1))


def test_fog_of_war_reveals_only_what_was_seen():
    env = LockedRoomEnv("simple-door-key")
    obs, _ = env.reset(seed=5)
    seen = obs[..., 0] != UNSEEN
    assert 0 < seen.sum() <= 9  # a 3x3 view at most
    assert (obs[~seen] == UNSEEN).all()
    x, y = env.agent_pos
    assert obs[x, y, 0] == 10 and obs[x, y, 3] == env.agent_dir  # the agent's own cell
    others = seen.copy()
    others[x, y] = False
    assert (obs[others, 3] == NO_AGENT).all()
    before = seen.sum()
    for _ in range(4):  # turning round reveals more, and nothing is forgotten
        obs, *_ = env.step(env.actions.left)
    assert (obs[..., 0] != UNSEEN).sum() > before
    assert (obs[seen, 0] != UNSEEN).all()


def test_success_is_opening_the_door_with_its_key():
    env = LockedRoomEnv("simple-door-key")
    env.reset(seed=2)
    key = next(c for c in env.grid.grid if c is not None and c.type == "key")
    env.grid.set(*key.cur_pos, None)
    env.carrying = key
    x, y = env.door_pos
    w, h = env.room_size
    inside = (1 if x == 0 else w - 2 if x == w - 1 else x, 1 if y == 0 else h - 2 if y == h - 1
              else y)
    env.agent_pos = np.array(inside)
    env.agent_dir = [(1, 0), (0, 1), (-1, 0), (0, -1)].index(
        (int(np.sign(x - inside[0])), int(np.sign(y - inside[1]))))
    _, reward, terminated, truncated, info = env.step(env.actions.toggle)
    assert terminated and not truncated and info["success"] and 0 < reward <= 1


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="task='kitchen'"):
        LockedRoomEnv("kitchen")
    env = LockedRoomEnv("simple-door-key")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action 9"):
        env.step(9)


def test_test_seeds_are_held_out():
    assert len(TEST_SEEDS) == 100 and not set(TEST_SEEDS) & set(TRAIN_SEEDS)
