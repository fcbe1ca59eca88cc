"""Scripted MiniGrid options (explore, pick up a key, open a box, open a door) and their
termination tests, acting on what the agent has seen (the env's fog-of-war memory)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from minigrid.core.constants import COLOR_NAMES, COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX

from when2ask_manip.minigrid.names import OPTIONS_VERSIONS
from when2ask_manip.minigrid.rooms import MAX_ROOM, UNSEEN, LockedRoomEnv

LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = range(6)  # MiniGrid's action ids
DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # direction id -> (dx, dy): east, south, west, north
KINDS = {"key": "pick up the {} key", "box": "open the {} box", "door": "open the {} door"}
EMPTY, WALL, DOOR, KEY, BOX = (OBJECT_TO_IDX[k] for k in ("empty", "wall", "door", "key", "box"))
OPEN = STATE_TO_IDX["open"]
EXPLORE = "explore"


def option_names() -> tuple[str, ...]:
    """Every option, in a fixed order: explore, then per colour its key, box and door."""
    return (EXPLORE, *(KINDS[k].format(c) for c in COLOR_NAMES for k in KINDS))


@dataclass(frozen=True)
class GridOption:
    """An option name split into what it does and to which object."""

    kind: str  # "explore", "key", "box" or "door"
    colour: str = ""

    @classmethod
    def parse(cls, name: str) -> GridOption:
        if name == EXPLORE:
            return cls(EXPLORE)
        for kind, pattern in KINDS.items():
            for colour in COLOR_NAMES:
                if name == pattern.format(colour):
                    return cls(kind, colour)
        raise ValueError(f"unknown MiniGrid option {name!r}; allowed: {list(option_names())}")


def known(env: LockedRoomEnv, kind: int, colour: str) -> list[tuple[int, int]]:
    """Cells where the agent last saw an object of this type and colour."""
    m = env.memory
    hits = np.argwhere((m[..., 0] == kind) & (m[..., 1] == COLOR_TO_IDX[colour]))
    return [(int(x), int(y)) for x, y in hits]


def _passable(env: LockedRoomEnv, optimistic: bool) -> np.ndarray:
    """(W, H) cells the agent may plan through: seen empty floor or open doors, and (if
    optimistic) cells not seen yet."""
    m = env.memory
    ok = (m[..., 0] == EMPTY) | ((m[..., 0] == DOOR) & (m[..., 2] == OPEN))
    if optimistic:
        ok |= m[..., 0] == UNSEEN
    return ok


def _first_step(env: LockedRoomEnv, goals: set[tuple[int, int]], optimistic: bool = True
                ) -> tuple[int, int] | None:
    """The neighbour cell to move to on a shortest path to any goal cell (the agent's own
    cell if it is one), or None if no goal is reachable."""
    start = tuple(int(v) for v in env.agent_pos)
    if start in goals:
        return start
    ok = _passable(env, optimistic)
    parent = {start: start}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        for dx, dy in DIRS:
            nxt = (cell[0] + dx, cell[1] + dy)
            if nxt in parent or not (0 <= nxt[0] < MAX_ROOM and 0 <= nxt[1] < MAX_ROOM):
                continue
            if not ok[nxt] and nxt not in goals:
                continue
            parent[nxt] = cell
            if nxt in goals:
                while parent[nxt] != start:
                    nxt = parent[nxt]
                return nxt
            queue.append(nxt)
    return None


def _turn_to(env: LockedRoomEnv, target: tuple[int, int]) -> int:
    """FORWARD if the neighbour `target` is ahead, else the turn toward it."""
    dx, dy = target[0] - env.agent_pos[0], target[1] - env.agent_pos[1]
    want = DIRS.index((int(np.sign(dx)), int(np.sign(dy))))
    if want == env.agent_dir:
        return FORWARD
    return RIGHT if (want - env.agent_dir) % 4 == 1 else LEFT


def _approach(env: LockedRoomEnv, target: tuple[int, int], use: int) -> int:
    """Walk next to `target`, face it and `use` it (PICKUP or TOGGLE)."""
    x, y = target
    ok = _passable(env, False)
    beside = {(x + dx, y + dy) for dx, dy in DIRS}
    beside = {c for c in beside if 0 <= c[0] < MAX_ROOM and 0 <= c[1] < MAX_ROOM and ok[c]}
    here = tuple(int(v) for v in env.agent_pos)
    if here in beside:
        return use if tuple(env.front_pos) == target else _turn_to(env, target)
    step = _first_step(env, beside, optimistic=False) or _first_step(env, beside)
    return LEFT if step is None else _turn_to(env, step)


def _beside_seen_door(env: LockedRoomEnv, cell: tuple[int, int]) -> bool:
    """Whether `cell` neighbours a cell the agent has seen a door in."""
    m = env.memory[..., 0]
    return any(0 <= cell[0] + dx < MAX_ROOM and 0 <= cell[1] + dy < MAX_ROOM
               and m[cell[0] + dx, cell[1] + dy] == DOOR for dx, dy in DIRS)


NEIGHBOURS = tuple((dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy)


def _view(x: int, y: int, d: int, size: int) -> list[tuple[int, int]]:
    """The cells the agent's view covers from (x, y) facing d (MiniGrid's: `size` rows ahead
    counting its own, size // 2 to each side), occlusion aside."""
    (fx, fy), half = DIRS[d], size // 2
    return [(x + fx * k - fy * s, y + fy * k + fx * s)
            for k in range(size) for s in range(-half, half + 1)]


def _explore_frontier(env: LockedRoomEnv) -> int:
    """Explore, version 2: the first action of the fewest turns and steps (over seen floor)
    after which the view covers a cell not seen yet that neighbours a seen floor cell (so it
    is in the room, not beyond its walls); LEFT where no such cell is left or reachable."""
    m = env.memory[..., 0]
    unseen = m == UNSEEN
    floor = _passable(env, False)
    seen_inside = (m != UNSEEN) & (m != WALL) & (m != DOOR)  # floor and objects
    near = np.zeros_like(unseen)  # unseen cells 8-adjacent to a seen cell inside the room
    for dx, dy in NEIGHBOURS:
        shifted = np.zeros_like(seen_inside)
        shifted[max(dx, 0):MAX_ROOM + min(dx, 0), max(dy, 0):MAX_ROOM + min(dy, 0)] = \
            seen_inside[max(-dx, 0):MAX_ROOM + min(-dx, 0), max(-dy, 0):MAX_ROOM + min(-dy, 0)]
        near |= shifted
    targets = unseen & near
    if not targets.any():
        return LEFT
    size = env.agent_view_size

    def shows_new(state: tuple[int, int, int]) -> bool:
        return any(0 <= cx < MAX_ROOM and 0 <= cy < MAX_ROOM and targets[cx, cy]
                   for cx, cy in _view(*state, size))

    start = (int(env.agent_pos[0]), int(env.agent_pos[1]), int(env.agent_dir))
    first = {start: None}
    queue = deque([start])
    while queue:
        x, y, d = state = queue.popleft()
        fx, fy = DIRS[d]
        moves = [(LEFT, (x, y, (d - 1) % 4)), (RIGHT, (x, y, (d + 1) % 4))]
        if 0 <= x + fx < MAX_ROOM and 0 <= y + fy < MAX_ROOM and floor[x + fx, y + fy]:
            moves.append((FORWARD, (x + fx, y + fy, d)))
        for action, nxt in moves:
            if nxt in first:
                continue
            first[nxt] = action if state == start else first[state]
            if shows_new(nxt):
                return first[nxt]
            queue.append(nxt)
    return LEFT


def room_seen(env: LockedRoomEnv) -> bool:
    """Explore's termination test (the paper's): the walls and doors seen so far close a
    rectangle, and no cell inside it is unseen."""
    m = env.memory[..., 0]
    edge = np.argwhere((m == WALL) | (m == DOOR))
    if len(edge) == 0:
        return False
    (x0, y0), (x1, y1) = edge.min(axis=0), edge.max(axis=0)
    box = m[x0:x1 + 1, y0:y1 + 1]
    rim = np.concatenate([box[0], box[-1], box[:, 0], box[:, -1]])
    return bool(np.isin(rim, (WALL, DOOR)).all() and (box[1:-1, 1:-1] != UNSEEN).all())




class GridSkill:
    """One option's scripted policy: `start(env)` when the option begins, `act(env)` -> a
    MiniGrid action, `done(env)`: its termination test (checked after each step).

    `version` 1 is the options as the paper describes them (Explore a preset sweep that an
    object in its lane stops); 2 mends where the options, not the asking policy, lost
    episodes (docs/minigrid.md): Explore walks to the nearest seen floor cell beside an unseen
    one and faces it (frontier exploration: it goes round what blocks it), and a key put
    down to pick up another is not put down beside a seen door (where it blocked the door)."""

    time_limit = MAX_ROOM * MAX_ROOM  # no option-level limit: the episode's is the same

    def __init__(self, name: str, version: int = 1) -> None:
        if version not in OPTIONS_VERSIONS:
            raise ValueError(f"options version {version!r} is not allowed; use one of "
                             f"{list(OPTIONS_VERSIONS)}")
        self.name = name
        self.version = version
        self.option = GridOption.parse(name)
        self._toggled_locked = False
        self._path: list[int] = []
        self._at_corner = False
        self._rng = np.random.default_rng(0)

    def start(self, env: LockedRoomEnv) -> None:
        self._toggled_locked = False
        # Explore (the paper's preset rule): face west, walk to the wall, then north to the
        # north-west corner, then sweep east and west, moving a view's depth south at each wall.
        # It reads only the cell ahead: walls and doors turn it, anything else in its lane
        # (a key, a box, a ball) blocks it until the option is left.
        self._path = {0: [LEFT, LEFT], 1: [RIGHT], 2: [], 3: [LEFT]}[env.agent_dir]
        self._at_corner = False

    def target(self, env: LockedRoomEnv) -> tuple[int, int] | None:
        o = self.option
        if o.kind == EXPLORE:
            return None
        cells = known(env, {"key": KEY, "box": BOX, "door": DOOR}[o.kind], o.colour)
        if not cells:
            return None
        here = np.asarray(env.agent_pos)
        return min(cells, key=lambda c: abs(c[0] - here[0]) + abs(c[1] - here[1]))

    def done(self, env: LockedRoomEnv) -> bool:
        o = self.option
        if o.kind == EXPLORE:
            return room_seen(env)
        held = env.carrying
        if o.kind == "key" and held is not None and held.type == "key" and \
                held.color == o.colour:
            return True
        if o.kind == "door" and (env.door.is_open or self._toggled_locked):
            return True
        return self.target(env) is None  # nothing (left) to act on: the box opened, or unseen

    def act(self, env: LockedRoomEnv) -> int:
        o = self.option
        if o.kind == EXPLORE:
            return self._explore(env)
        target = self.target(env)
        if target is None:
            return LEFT  # look around; done() already tells the mediator
        if o.kind == "key":
            held = env.carrying
            if held is not None and not (held.type == "key" and held.color == o.colour):
                front = tuple(env.front_pos)
                free = env.grid.get(*front) is None
                if free and self.version >= 2 and _beside_seen_door(env, front):
                    free = False  # a key there would block the door's only way in
                return DROP if free else LEFT  # one object at a time: put the other down
            return _approach(env, target, PICKUP)
        action = _approach(env, target, TOGGLE)
        if o.kind == "door" and action == TOGGLE and env.door.is_locked:
            held = env.carrying
            self._toggled_locked = not (held is not None and held.type == "key"
                                        and held.color == env.door.color)
        return action

    def _explore(self, env: LockedRoomEnv) -> int:
        if self.version >= 2:
            return _explore_frontier(env)
        if self._path:
            return self._path.pop(0)
        ahead = env.memory[tuple(env.front_pos)][0]
        if ahead not in (WALL, DOOR):
            return FORWARD
        facing = env.agent_dir
        if not self._at_corner:  # west wall: turn north; north wall: the corner, turn east
            self._at_corner = facing == 3
            return RIGHT
        view = env.agent_view_size
        if facing == 0:  # east wall: south a view's depth, then face west
            self._path = [FORWARD] * view + [RIGHT]
            return RIGHT
        if facing == 2:  # west wall: south, then face east
            self._path = [FORWARD] * view + [LEFT]
            return LEFT
        return RIGHT if facing == 3 else int(self._rng.integers(0, 2))  # south wall: either way
