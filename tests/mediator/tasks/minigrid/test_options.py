"""MiniGrid's scripted options: names, termination tests on hand-made grids, and every room
solved under an oracle planner."""

from __future__ import annotations

import numpy as np
import pytest
from minigrid.core.world_object import Key

from when2ask_manip.mediator.tasks.minigrid.options import (
    DOOR,
    EXPLORE,
    KEY,
    GridOption,
    GridSkill,
    known,
    option_names,
    room_seen,
)
from when2ask_manip.minigrid.names import ROOMS
from when2ask_manip.minigrid.rooms import UNSEEN, LockedRoomEnv


def test_option_names_round_trip():
    names = option_names()
    assert names[0] == EXPLORE and len(names) == 1 + 6 * 3 and len(set(names)) == len(names)
    for name in names:
        o = GridOption.parse(name)
        assert o.kind in ("explore", "key", "box", "door")
    with pytest.raises(ValueError, match="unknown MiniGrid option 'fly'"):
        GridOption.parse("fly")


def test_room_seen_on_hand_made_memories():
    env = LockedRoomEnv("simple-door-key")
    env.reset(seed=0)
    w, h = env.room_size
    env.memory[:] = UNSEEN
    assert not room_seen(env)
    env.memory[:w, :h, 0] = 1  # all floor...
    env.memory[:w, 0, 0] = env.memory[:w, h - 1, 0] = 2  # ...inside walls
    env.memory[0, :h, 0] = env.memory[w - 1, :h, 0] = 2
    assert room_seen(env)
    env.memory[w // 2, h // 2, 0] = UNSEEN  # one cell inside not seen
    assert not room_seen(env)
    env.memory[w // 2, h // 2, 0] = 1
    env.memory[0, 1, 0] = UNSEEN  # a gap in the wall: the room is not closed yet
    assert not room_seen(env)


def test_key_option_terminates_when_its_key_is_held():
    env = LockedRoomEnv("colored-door-key")
    env.reset(seed=1)
    env.memory[:] = UNSEEN
    colour = env.door.color
    skill = GridSkill(f"pick up the {colour} key")
    skill.start(env)
    assert skill.done(env)  # no such key seen: nothing to do, the mediator may ask
    env.memory[2, 2, :3] = (KEY, 4, 0)  # a yellow key seen (colour id 4)
    held = "red" if colour != "red" else "blue"
    env.carrying = Key(held)
    assert GridSkill("pick up the yellow key").done(env) is (held == "yellow")
    env.carrying = Key("yellow")
    assert GridSkill("pick up the yellow key").done(env)


def _oracle(env: LockedRoomEnv) -> str:
    """The right skill from the true state (the door's colour even unseen)."""
    colour, held = env.door.color, env.carrying
    if held is not None and held.color == colour and known(env, DOOR, colour):
        return f"open the {colour} door"
    if known(env, KEY, colour):
        return f"pick up the {colour} key"
    boxes = np.argwhere(env.memory[..., 0] == 7)
    if len(boxes):
        x, y = boxes[0]
        return f"open the {env.grid.get(int(x), int(y)).color} box"
    return EXPLORE


@pytest.mark.parametrize("room", ROOMS)
def test_options_solve_every_room_under_an_oracle_planner(room):
    """Asking at every step (the options' switches are what the mediator does), the options
    open the door in most episodes; the misses are Explore stalled behind an object, the
    paper's preset rule (it turns only at walls and doors)."""
    wins = 0
    for seed in range(30):
        env = LockedRoomEnv(room)
        env.reset(seed=seed)
        skill, over, info = None, False, {}
        while not over:
            name = _oracle(env)
            if skill is None or name != skill.name:
                skill = GridSkill(name)
                skill.start(env)
            _, _, terminated, truncated, info = env.step(skill.act(env))
            over = terminated or truncated
        wins += info["success"]
    assert wins >= (15 if room == "colored-door-key" else 27), wins
