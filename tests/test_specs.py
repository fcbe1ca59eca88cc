"""Episode specs: shipped files, disjoint splits, and dimensions that match the MJCF."""

from __future__ import annotations

import numpy as np
import pytest

from when2ask_manip import specs
from when2ask_manip.config import PickPlaceConfig
from when2ask_manip.floorplan import FloorPlan, Obstacle
from when2ask_manip.sim import KitchenSim


def test_split_sizes_and_disjoint_layouts():
    train, test = specs.load_specs("train"), specs.load_specs("test")
    assert len(train) == specs.SPLIT_SIZES["train"] == 1000 and len(test) == 100
    assert not {s.seed for s in train} & {s.seed for s in test}
    assert [s.seed for s in train] == [10_000 + k for k in range(1000)]
    assert [s.index for s in train] == list(range(1000))
    layout = lambda s: (s.table_xy, s.apple_offset, s.counter_y, s.furniture)  # noqa: E731
    assert not {layout(s) for s in train} & {layout(s) for s in test}
    assert len({layout(s) for s in test}) == len(test)


@pytest.mark.parametrize("split", specs.SPLITS)
def test_shipped_files_are_what_the_generator_makes(split):
    shipped = specs.load_specs(split)
    for index in sorted({i for i in (0, 7, 31, 32, 517) if i < len(shipped)} | {len(shipped) - 1}):
        assert specs.generate_spec(split, index) == shipped[index]


def test_every_spec_connects_table_and_sink():
    for spec in specs.load_specs("test")[:20]:
        plan = spec.floor_plan()
        path = plan.shortest_path(spec.table_approach(specs.PRE_APPROACH_STANDOFF)[:2],
                                  spec.sink_approach(specs.PRE_APPROACH_STANDOFF)[:2])
        assert path is not None


def test_unknown_split_is_rejected():
    with pytest.raises(ValueError, match="'dev'"):
        specs.load_specs("dev")


def test_footprint_constants_match_the_compiled_scene():
    sim = KitchenSim(PickPlaceConfig())
    m = sim.model
    top = m.geom("table_top")
    assert m.geom_pos[top.id][2] + m.geom_size[top.id][2] == pytest.approx(specs.TABLE_HEIGHT)
    assert tuple(m.geom_size[top.id][:2]) == pytest.approx(specs.TABLE_HALF)
    cab = m.geom("counter_cabinet").id
    assert tuple(m.geom_size[cab][:2]) == pytest.approx(specs.COUNTER_HALF)
    front = m.geom("counter_front").id
    assert m.geom_pos[front][2] + m.geom_size[front][2] == pytest.approx(specs.COUNTER_HEIGHT)
    assert tuple(m.site_size[sim.sink_site][:2]) == pytest.approx(specs.SINK_HALF)


def test_obstacle_distance_and_paths_avoid_obstacles():
    box = Obstacle((0.0, 0.0), (0.5, 0.5))
    assert box.distance(np.array([1.0, 0.0])) == pytest.approx(0.5)
    assert box.distance(np.array([0.0, 0.0])) == pytest.approx(-0.5)
    plan = FloorPlan([Obstacle((0.0, 0.0), (0.3, 1.5))])
    path = plan.shortest_path(np.array([-1.5, 0.0]), np.array([1.5, 0.0]))
    assert path is not None
    pairs = zip(path[:-1], path[1:], strict=True)
    dense = np.concatenate([np.linspace(a, b, 20) for a, b in pairs])
    assert plan.clearance(dense).min() >= plan.robot_radius
    walled = FloorPlan([Obstacle((0.0, 0.0), (0.3, 3.0))])
    assert walled.shortest_path(np.array([-1.5, 0.0]), np.array([1.5, 0.0])) is None
