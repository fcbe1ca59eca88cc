"""The 2-D floor plan of an episode: obstacles, clearance, and grid shortest paths for the base."""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

ROOM_HALF = 3.0  # m, inner half-size of the square room
ROBOT_RADIUS = 0.45  # m, circle around the base's rotation centre that holds its footprint
GRID_RES = 0.05  # m per cell of the planning grid
# Extra wall clearance: the arm at rest reaches 0.67 m ahead of the base pivot at 1.07 m height,
# above every piece of furniture but not above the walls, so turning near a wall needs room.
WALL_EXTRA = 0.25


@dataclass(frozen=True)
class Obstacle:
    """A footprint on the floor: an oriented box (half sizes) or a circle (radius = half[0])."""

    center: tuple[float, float]
    half: tuple[float, float]
    yaw: float = 0.0
    circle: bool = False

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) from points (..., 2) to this footprint; negative inside."""
        d = points - np.asarray(self.center)
        if self.circle:
            return np.linalg.norm(d, axis=-1) - self.half[0]
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], -1)
        q = np.abs(local) - np.asarray(self.half)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(np.max(q, axis=-1), 0.0)
        return outside + inside


class FloorPlan:
    """Clearance map of one layout and A* paths on it for a disc-shaped robot."""

    def __init__(self, obstacles: list[Obstacle], robot_radius: float = ROBOT_RADIUS) -> None:
        self.obstacles = list(obstacles)
        self.robot_radius = robot_radius
        n = int(round(2 * ROOM_HALF / GRID_RES))
        self._n = n
        centers = -ROOM_HALF + GRID_RES * (np.arange(n) + 0.5)
        gx, gy = np.meshgrid(centers, centers, indexing="ij")
        self._cells = np.stack([gx, gy], -1)  # (n, n, 2) cell centres, index [ix, iy]
        self.clearance_grid = self.clearance(self._cells)  # (n, n) metres

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (m) from points (..., 2) to the nearest obstacle or wall."""
        points = np.asarray(points, dtype=np.float64)
        walls = ROOM_HALF - WALL_EXTRA - np.max(np.abs(points), axis=-1)
        dist = walls
        for obstacle in self.obstacles:
            dist = np.minimum(dist, obstacle.distance(points))
        return dist

    def is_free(self, xy: np.ndarray, margin: float = 0.0) -> bool:
        """Whether the robot's disc centred at xy clears every obstacle by `margin` metres."""
        return bool(self.clearance(np.asarray(xy)) >= self.robot_radius + margin)

    def _cell(self, xy: np.ndarray) -> tuple[int, int]:
        idx = np.floor((np.asarray(xy) + ROOM_HALF) / GRID_RES).astype(int)
        idx = np.clip(idx, 0, self._n - 1)
        return int(idx[0]), int(idx[1])

    def shortest_path(self, start: np.ndarray, goal: np.ndarray,
                      margin: float = 0.05) -> list[np.ndarray] | None:
        """Waypoints from start to goal (both xy) keeping the disc clear, or None if blocked.

        Cells closer than robot_radius + margin are blocked; a cost that grows near obstacles
        keeps the path in the open. Start and goal cells are allowed even when tight, so a robot
        parked close to furniture can still leave. The path is shortened by line-of-sight.
        """
        free = self.clearance_grid >= self.robot_radius + margin
        s, g = self._cell(start), self._cell(goal)
        free[s] = free[g] = True
        near = np.clip(0.4 - (self.clearance_grid - self.robot_radius), 0.0, None) * 4.0
        steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
                 (1, 1, 1.414), (1, -1, 1.414), (-1, 1, 1.414), (-1, -1, 1.414)]
        best = {s: 0.0}
        parent: dict[tuple[int, int], tuple[int, int]] = {}
        frontier = [(0.0, s)]
        while frontier:
            _, cell = heapq.heappop(frontier)
            if cell == g:
                break
            base = best[cell]
            for dx, dy, length in steps:
                nxt = (cell[0] + dx, cell[1] + dy)
                if not (0 <= nxt[0] < self._n and 0 <= nxt[1] < self._n) or not free[nxt]:
                    continue
                cost = base + length * (1.0 + near[nxt])
                if cost < best.get(nxt, np.inf):
                    best[nxt] = cost
                    parent[nxt] = cell
                    h = np.hypot(g[0] - nxt[0], g[1] - nxt[1])
                    heapq.heappush(frontier, (cost + h, nxt))
        if g not in best:
            return None
        cells = [g]
        while cells[-1] != s:
            cells.append(parent[cells[-1]])
        points = [self._cells[c] for c in reversed(cells)]
        points[0], points[-1] = np.asarray(start, float), np.asarray(goal, float)
        return self._shortcut(points, free)

    def _shortcut(self, points: list[np.ndarray], free: np.ndarray) -> list[np.ndarray]:
        out = [points[0]]
        i = 0
        while i < len(points) - 1:
            j = len(points) - 1
            while j > i + 1 and not self._visible(points[i], points[j], free):
                j -= 1
            out.append(points[j])
            i = j
        return out

    def _visible(self, a: np.ndarray, b: np.ndarray, free: np.ndarray) -> bool:
        n = max(2, int(np.linalg.norm(b - a) / (GRID_RES / 2)))
        for t in np.linspace(0.0, 1.0, n):
            if not free[self._cell(a + t * (b - a))]:
                return False
        return True


class GeodesicField:
    """Shortest free-space distance (m) from every grid cell to one goal, for dense rewards."""

    def __init__(self, plan: FloorPlan, goal: np.ndarray, margin: float = 0.0) -> None:
        n = plan._n
        free = plan.clearance_grid >= plan.robot_radius + margin
        g = plan._cell(goal)
        free[g] = True
        dist = np.full((n, n), np.inf)
        dist[g] = 0.0
        frontier = [(0.0, g)]
        steps = [(1, 0, 1.0), (-1, 0, 1.0), (0, 1, 1.0), (0, -1, 1.0),
                 (1, 1, 1.414), (1, -1, 1.414), (-1, 1, 1.414), (-1, -1, 1.414)]
        while frontier:
            d, cell = heapq.heappop(frontier)
            if d > dist[cell]:
                continue
            for dx, dy, length in steps:
                nxt = (cell[0] + dx, cell[1] + dy)
                if 0 <= nxt[0] < n and 0 <= nxt[1] < n and free[nxt]:
                    nd = d + length * GRID_RES
                    if nd < dist[nxt]:
                        dist[nxt] = nd
                        heapq.heappush(frontier, (nd, nxt))
        # Cells the robot cannot occupy get their Euclidean distance plus a detour allowance,
        # so a robot pressed against furniture still sees a gradient.
        cells = plan._cells
        euclid = np.linalg.norm(cells - np.asarray(goal)[:2], axis=-1)
        self._dist = np.where(np.isfinite(dist), dist, euclid + 1.0)
        self._plan = plan
        self._goal = np.asarray(goal, dtype=np.float64)[:2]

    def distance(self, xy: np.ndarray) -> float:
        """Geodesic distance from xy; the exact Euclidean distance inside the goal's cell."""
        xy = np.asarray(xy, dtype=np.float64)
        near = float(np.linalg.norm(xy - self._goal))
        return near if near < 2 * GRID_RES else float(self._dist[self._plan._cell(xy)])
