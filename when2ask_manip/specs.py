"""Episode specs: one episode's layout (table, apple, sink, furniture), generated from seeds."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from when2ask_manip.atomic import write_json_atomic  # noqa: F401 (re-exported)
from when2ask_manip.floorplan import ROOM_HALF, FloorPlan, Obstacle
from when2ask_manip.paths import asset_path

SPEC_VERSION = 1
SPLITS = ("train", "test")
SPLIT_SIZES = {"train": 1000, "test": 100}  # training layouts (index k: seed 10,000 + k); held out
SPLIT_BASE_SEED = {"train": 10_000, "test": 20_000}  # disjoint seed ranges

# Footprints matching assets/kitchen.xml (tests check them against the compiled model).
TABLE_HALF = (0.4, 0.3)
TABLE_HEIGHT = 0.75
COUNTER_HALF = (0.325, 1.0)
COUNTER_X = -ROOM_HALF + COUNTER_HALF[0]
COUNTER_HEIGHT = 0.92
SINK_HALF = (0.2, 0.25)
FURNITURE_FOOTPRINTS = (  # (half sizes, circle) of furniture0..2
    ((0.25, 0.25), False),
    ((0.22, 0.22), True),
    ((0.35, 0.2), False),
)
# Base standoff: distance from the base's rotation centre to the table or counter edge when the
# robot faces it (footprint front is 0.36 m ahead of the centre, plus a 5 cm gap).
APPROACH_STANDOFF = 0.42
# Where the base lines up before driving straight in: far enough out for the grid planner.
PRE_APPROACH_STANDOFF = 0.75


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode's fixed layout; the robot's start pose is drawn at reset instead."""

    split: str  # "train" or "test"
    index: int  # position in its split
    seed: int  # generator seed that produced it
    table_xy: tuple[float, float]  # table footprint centre (m)
    apple_offset: tuple[float, float]  # apple position on the table top, from the table centre (m)
    counter_y: float  # counter (and sink basin) centre along the west wall (m)
    furniture: tuple[tuple[float, float, float] | None, ...]  # (x, y, yaw) per piece, None = unused

    @property
    def apple_xy(self) -> np.ndarray:
        return np.asarray(self.table_xy) + np.asarray(self.apple_offset)

    @property
    def sink_xy(self) -> np.ndarray:
        return np.array([COUNTER_X, self.counter_y])

    def table_approach(self, standoff: float = APPROACH_STANDOFF) -> np.ndarray:
        """Base pose (x, y, yaw) facing the apple across the table's west edge."""
        x = self.table_xy[0] - TABLE_HALF[0] - standoff
        return np.array([x, self.apple_xy[1], 0.0])

    def sink_approach(self, standoff: float = APPROACH_STANDOFF) -> np.ndarray:
        """Base pose (x, y, yaw) facing the sink across the counter's front edge."""
        x = COUNTER_X + COUNTER_HALF[0] + standoff
        return np.array([x, self.counter_y, np.pi])

    def obstacles(self) -> list[Obstacle]:
        """Floor footprints of the table, the counter and the furniture in use."""
        out = [Obstacle(tuple(self.table_xy), TABLE_HALF),
               Obstacle((COUNTER_X, self.counter_y), COUNTER_HALF)]
        for pose, (half, circle) in zip(self.furniture, FURNITURE_FOOTPRINTS, strict=False):
            if pose is not None:
                out.append(Obstacle((pose[0], pose[1]), half, pose[2], circle))
        return out

    def floor_plan(self) -> FloorPlan:
        return FloorPlan(self.obstacles())


def generate_spec(split: str, index: int) -> EpisodeSpec:
    """Draws a layout from the split's seed; retries until both approach poses are connected."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; allowed: {SPLITS}")
    seed = SPLIT_BASE_SEED[split] + index
    rng = np.random.default_rng(seed)
    def draw(low: float, high: float) -> float:
        return round(float(rng.uniform(low, high)), 4)

    for _ in range(1000):
        table = (draw(1.0, 2.2), draw(-1.9, 1.9))
        apple = (draw(-0.32, -0.14), draw(-0.2, 0.2))
        counter_y = draw(-1.7, 1.7)
        n_furniture = int(rng.integers(1, 4))
        used = rng.permutation(3)[:n_furniture]
        furniture: list[tuple[float, float, float] | None] = [None, None, None]
        for k in used:
            furniture[k] = (draw(-1.9, 2.4), draw(-2.5, 2.5), draw(-np.pi, np.pi))
        spec = EpisodeSpec(split, index, seed, table, apple, counter_y, tuple(furniture))
        if _layout_ok(spec):
            return spec
    raise RuntimeError(f"no valid layout found for split={split} index={index}")


def _layout_ok(spec: EpisodeSpec) -> bool:
    plan = spec.floor_plan()
    table_pre = spec.table_approach(PRE_APPROACH_STANDOFF)[:2]
    sink_pre = spec.sink_approach(PRE_APPROACH_STANDOFF)[:2]
    # Both lining-up poses need room around them, and the straight drive in from each to its
    # final pose must clear the furniture and the walls.
    if not (plan.is_free(table_pre, 0.1) and plan.is_free(sink_pre, 0.1)):
        return False
    fixed = spec.obstacles()[:2]
    movable = FloorPlan(spec.obstacles()[2:])
    for pose in (spec.table_approach(), spec.sink_approach()):
        if not movable.is_free(pose[:2], 0.1):
            return False
    for obstacle in spec.obstacles()[2:]:
        probe = np.asarray(obstacle.center)
        if any(o.distance(probe) < max(obstacle.half) + 0.3 for o in fixed):
            return False
    return plan.shortest_path(table_pre, sink_pre, margin=0.1) is not None


def spec_file(split: str) -> Path:
    return asset_path("specs", f"{split}_v{SPEC_VERSION}.json")


def write_specs(directory: Path) -> list[Path]:
    """Regenerates every split's spec file under `directory` (atomic writes)."""
    paths = []
    for split in SPLITS:
        specs = [asdict(generate_spec(split, i)) for i in range(SPLIT_SIZES[split])]
        payload = {"format_version": SPEC_VERSION, "split": split, "specs": specs}
        path = Path(directory) / f"{split}_v{SPEC_VERSION}.json"
        write_json_atomic(path, payload)
        paths.append(path)
    return paths


def load_specs(split: str) -> list[EpisodeSpec]:
    """The versioned spec list of a split, as shipped in assets/specs/."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; allowed: {SPLITS}")
    payload = json.loads(spec_file(split).read_text())
    if payload.get("format_version") != SPEC_VERSION:
        raise ValueError(f"spec file {spec_file(split)} has format_version "
                         f"{payload.get('format_version')!r}; this code reads {SPEC_VERSION}")
    return [_spec_from_dict(d) for d in payload["specs"]]


def _spec_from_dict(d: dict) -> EpisodeSpec:
    return EpisodeSpec(
        split=d["split"], index=int(d["index"]), seed=int(d["seed"]),
        table_xy=tuple(d["table_xy"]), apple_offset=tuple(d["apple_offset"]),
        counter_y=float(d["counter_y"]),
        furniture=tuple(None if f is None else tuple(f) for f in d["furniture"]),
    )
