"""Seeded scenario sets: deterministic per (seed, index), and every placement rule holds."""

import itertools
import math

import numpy as np
import pytest

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.evaluation import build_scenario
from orncbf.sim import box_signed_distance
from orncbf.sim.layouts import box_gap
from schemas.evaluation import EvaluationSpecError, parse_evaluation_spec


def spec_with(world, count=12, **fields):
    return parse_evaluation_spec({"sets": [{"name": "s", "count": count, "seed": 3, "world": world}], **fields})


def test_same_seed_and_index_give_the_same_scenario_and_indices_differ():
    spec = spec_with({"kind": "forest", "radius_range": [0.2, 1.0]})
    dynamics = DoubleIntegrator2D()
    first, again = (build_scenario(spec, spec.sets[0], 4, dynamics) for _ in range(2))
    np.testing.assert_array_equal(first.world.discs, again.world.discs)
    other = build_scenario(spec, spec.sets[0], 5, dynamics)
    assert not np.array_equal(first.world.discs, other.world.discs)
    with pytest.raises(ValueError, match="outside set 's'"):
        build_scenario(spec, spec.sets[0], 12, dynamics)


def test_in_and_out_of_domain_sets_share_their_centres_where_no_redraw_happens():
    dynamics = DoubleIntegrator2D()
    fixed = spec_with({"kind": "forest", "radius": 0.5})
    ranged = spec_with({"kind": "forest", "radius_range": [0.2, 1.0]})
    a = build_scenario(fixed, fixed.sets[0], 0, dynamics).world.discs
    b = build_scenario(ranged, ranged.sets[0], 0, dynamics).world.discs
    np.testing.assert_array_equal(a[0, :2], b[0, :2])  # the first disc is never redrawn for its neighbours
    assert np.all(a[:, 2] == 0.5) and np.all((b[:, 2] >= 0.2) & (b[:, 2] <= 1.0))


def test_forest_placement_rules():
    world = {"kind": "forest", "obstacles": 10, "radius_range": [0.2, 1.0], "gap": 0.3, "clearance": 1.0}
    spec = spec_with(world, count=20)
    for index in range(20):
        scenario = build_scenario(spec, spec.sets[0], index, DoubleIntegrator2D())
        discs = scenario.world.discs
        assert len(discs) == 10 and "found no place" not in scenario.label
        assert np.all((discs[:, 0] >= 2.0) & (discs[:, 0] <= 12.0) & (np.abs(discs[:, 1]) <= 2.0))
        for end in (scenario.start[:2], scenario.goal):
            assert np.all(np.hypot(*(discs[:, :2] - end).T) - discs[:, 2] >= 1.0)
        for p, q in itertools.combinations(discs, 2):
            assert math.hypot(p[0] - q[0], p[1] - q[1]) >= p[2] + q[2] + 0.3 - 1e-12
        np.testing.assert_array_equal(scenario.start, [0.0, 0.0, 0.0, 0.0])
        np.testing.assert_array_equal(scenario.goal, [14.0, 0.0])


def test_warehouse_placement_rules():
    spec = spec_with({"kind": "warehouse"}, count=20, dynamics={"name": "dubins_car"})
    for index in range(20):
        scenario = build_scenario(spec, spec.sets[0], index, DubinsCar())
        walls, elements = scenario.world.rectangles[:4], scenario.world.rectangles[4:]
        assert 1 <= len(elements) <= 1 + 5 + 4  # elements that find no place are left out
        line = scenario.start[:2] + np.linspace(0, 1, 1000)[:, None] * (scenario.goal - scenario.start[:2])
        assert np.any(box_signed_distance(line, elements[:1]) < 0)  # the blocking rack stands across the line
        assert elements[0][3] - elements[0][1] > elements[0][2] - elements[0][0]  # along y
        assert np.all(elements[:, 0] >= 1.5) and np.all(elements[:, 2] <= 18.0 - 1.5)
        assert np.all(elements[:, 1] >= -5.0 + 1.5) and np.all(elements[:, 3] <= 5.0 - 1.5)
        for a, b in itertools.combinations(elements, 2):
            assert box_gap(a, b) >= 1.5
        ends = np.stack([scenario.start[:2], scenario.goal])
        assert np.all(box_signed_distance(ends, elements) >= 2.5)
        assert scenario.world.clearance(scenario.start, 0.0) > 1.5  # walls included
        assert abs(scenario.start[2]) <= math.radians(20.0)
        assert walls[2][2] == 0.0 and walls[3][0] == 18.0


def test_invalid_specs_name_the_field():
    with pytest.raises(EvaluationSpecError, match="radius or radius_range, not both"):
        spec_with({"kind": "forest", "radius": 0.5, "radius_range": [0.2, 1.0]})
    with pytest.raises(EvaluationSpecError, match=r"filters .*one of \['orn', 'on'"):
        spec_with({"kind": "forest"}, filters=["orn", "mpc"])
    with pytest.raises(EvaluationSpecError, match="YAML reads a bare on as true"):
        spec_with({"kind": "forest"}, filters=["orn", True])
    with pytest.raises(EvaluationSpecError, match="set names"):
        parse_evaluation_spec({"sets": [{"name": "a", "count": 1}, {"name": "a", "count": 2}]})
    with pytest.raises(EvaluationSpecError, match=r"sets.0.world.kind: got 'moon', expected one of \['forest', 'wareh"):
        spec_with({"kind": "moon"})
    with pytest.raises(EvaluationSpecError, match=r"sensor.align: Input should be 'robot' or 'world' \(got 'map'\)"):
        parse_evaluation_spec({"sets": [{"name": "a", "count": 1}], "sensor": {"align": "map"}})
