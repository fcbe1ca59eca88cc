"""Five locked-door rooms on Farama's MiniGrid, observed as a full grid under fog of war."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from minigrid.core.constants import COLOR_NAMES, COLOR_TO_IDX, OBJECT_TO_IDX
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Ball, Box, Door, Key
from minigrid.minigrid_env import MiniGridEnv

# The paper's settings (its code: rooms of 5-10 cells a side walls included, a view of 3
# cells, max_steps = the largest room's area).
MIN_ROOM, MAX_ROOM = 5, 10
VIEW_SIZE = 3
MAX_STEPS = MAX_ROOM * MAX_ROOM
TRAIN_SEEDS = range(0, 10_000)  # reset seeds of training episodes
TEST_SEEDS = range(10_000, 10_100)  # the 100 held-out test episodes of every room
UNSEEN = -1  # every channel of a cell the agent has not seen yet
NO_AGENT = 4  # direction channel of a cell without the agent
AGENT = OBJECT_TO_IDX["agent"]
EMPTY = OBJECT_TO_IDX["empty"]

# room -> (key placement, keys, moving obstacles)
TASKS = {
    "simple-door-key": ("floor", 1, 0),
    "key-in-box": ("box", 1, 0),
    "random-box-key": ("random", 1, 0),
    "colored-door-key": ("floor", 2, 0),
    "moving-obstacle": ("floor", 1, 2),
}
class LockedRoomEnv(MiniGridEnv):
    """One room (5-10 cells a side, walls included) with a locked door in its wall; the episode
    succeeds when the door is opened, which needs the key of its colour.

    `task` picks the variant (TASKS): the key on the floor, in a box, either; two keys of
    different colours (one fits); or balls that move to a random free neighbour cell every
    step and block the way.

    Observation: the (MAX_ROOM, MAX_ROOM, 4) grid of (object, colour, state, direction) IDs
    (MiniGrid's encoding) of every cell the agent has seen, as last seen; cells never seen are
    all -1 (fog of war). The agent's own cell holds (agent, colour of what it carries or 0,
    type of what it carries or `empty`, its direction 0-3); elsewhere the direction is 4.
    Reward: MiniGrid's 1 - 0.9 * steps / max_steps when the door opens, else 0."""

    def __init__(self, task: str = "simple-door-key", max_steps: int = MAX_STEPS,
                 render_mode: str | None = None) -> None:
        if task not in TASKS:
            raise ValueError(f"task={task!r} is not allowed; use one of {sorted(TASKS)}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps <= 0:
            raise ValueError(f"max_steps={max_steps!r} is not allowed; it must be a positive int")
        self.task = task
        self.key_place, self.n_keys, self.n_balls = TASKS[task]
        super().__init__(mission_space=MissionSpace(mission_func=lambda: "open the door"),
                         width=MAX_ROOM, height=MAX_ROOM, max_steps=max_steps,
                         agent_view_size=VIEW_SIZE, see_through_walls=False,
                         render_mode=render_mode)
        self.observation_space = spaces.Box(UNSEEN, AGENT, (MAX_ROOM, MAX_ROOM, 4), np.int8)
        self.memory = np.full((MAX_ROOM, MAX_ROOM, 4), UNSEEN, np.int8)
        self.seen = np.zeros((MAX_ROOM, MAX_ROOM), bool)
        self.balls: list[Ball] = []

    # ------------------------------------------------------------------------------ layout
    def _gen_grid(self, width: int, height: int) -> None:
        self.grid = Grid(width, height)
        w, h = self._rand_int(MIN_ROOM, MAX_ROOM + 1), self._rand_int(MIN_ROOM, MAX_ROOM + 1)
        self.room_size = (w, h)
        self.grid.wall_rect(0, 0, w, h)
        side = self._rand_int(0, 4)  # 0 east, 1 south, 2 west, 3 north
        if side in (0, 2):
            pos = (w - 1 if side == 0 else 0, self._rand_int(1, h - 1))
        else:
            pos = (self._rand_int(1, w - 1), h - 1 if side == 1 else 0)
        colours = self._rand_subset(COLOR_NAMES, max(2, self.n_keys))
        self.door = Door(colours[0], is_locked=True)
        self.door_pos = pos
        self.grid.set(*pos, self.door)
        for k in range(self.n_keys):
            key = Key(colours[k])
            in_box = self.key_place == "box" or (self.key_place == "random" and self._rand_bool())
            if in_box:
                self.place_obj(Box(self._rand_elem(COLOR_NAMES), contains=key), (1, 1),
                               (w - 2, h - 2))
            else:
                self.place_obj(key, (1, 1), (w - 2, h - 2))
        self.balls = []
        for _ in range(self.n_balls):
            ball = Ball(self._rand_elem(COLOR_NAMES))
            self.place_obj(ball, (1, 1), (w - 2, h - 2))
            self.balls.append(ball)
        self.place_agent((1, 1), (w - 2, h - 2))
        self.mission = "open the door"

    # ------------------------------------------------------------------------------ dynamics
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self.memory = np.full((MAX_ROOM, MAX_ROOM, 4), UNSEEN, np.int8)
        self.seen = np.zeros((MAX_ROOM, MAX_ROOM), bool)
        return super().reset(seed=seed, options=options)

    def step(self, action: int):
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not allowed; use 0-{self.action_space.n - 1} "
                             f"(MiniGrid's {[a.name for a in self.actions]})")
        self._move_balls()
        obs, reward, terminated, truncated, info = super().step(action)
        if self.door.is_open and not terminated:
            terminated, reward = True, self._reward()
        info["success"] = bool(self.door.is_open)
        return obs, reward, terminated, truncated, info

    def _move_balls(self) -> None:
        """Each ball steps to a random free neighbour cell (or stays, if none is free)."""
        for ball in self.balls:
            if ball.cur_pos is None or self.carrying is ball:
                continue
            x, y = ball.cur_pos
            free = [(x + dx, y + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                    if self.grid.get(x + dx, y + dy) is None
                    and (x + dx, y + dy) != tuple(self.agent_pos)]
            if free:
                nx, ny = free[self._rand_int(0, len(free))]
                self.grid.set(x, y, None)
                self.grid.set(nx, ny, ball)
                ball.cur_pos = (nx, ny)

    # ------------------------------------------------------------------------------ observation
    def visible_cells(self) -> list[tuple[int, int]]:
        """Absolute cells the agent sees now (MiniGrid's view, walls and closed doors
        occlude)."""
        _, vis = self.gen_obs_grid()
        top_x, top_y, _, _ = self.get_view_exts()
        cells = []
        for x in range(max(0, top_x), min(self.width, top_x + VIEW_SIZE)):
            for y in range(max(0, top_y), min(self.height, top_y + VIEW_SIZE)):
                v = self.get_view_coords(x, y)
                if v is not None and vis[v[0], v[1]]:
                    cells.append((x, y))
        return cells

    def gen_obs(self) -> np.ndarray:
        for x, y in self.visible_cells():
            cell = self.grid.get(x, y)
            self.memory[x, y, :3] = cell.encode() if cell is not None else (EMPTY, 0, 0)
            self.memory[x, y, 3] = NO_AGENT
            self.seen[x, y] = True
        obs = self.memory.copy()
        x, y = self.agent_pos
        held = self.carrying
        obs[x, y] = (AGENT, COLOR_TO_IDX[held.color] if held else 0,
                     OBJECT_TO_IDX[held.type] if held else EMPTY, self.agent_dir)
        return obs
