"""The sensor's raster is conservative and exact to its definition (a cell is occupied iff its
closed square comes within `inflation` of an obstacle), in the library's grid frame."""

import numpy as np
import pytest

from orncbf.grid import cell_centres
from orncbf.sim import Sensor, SensorError, World


def random_world(rng):
    discs = np.column_stack([rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6), rng.uniform(0.05, 0.6, 6)])
    corners = rng.uniform(-3, 3, (4, 2))
    sizes = rng.uniform(0.05, 1.0, (4, 2))
    return World(discs=discs, rectangles=np.hstack([corners, corners + sizes]))


@pytest.mark.parametrize("inflation", [0.0, 0.17])
def test_every_point_of_an_inflated_obstacle_lies_in_an_occupied_cell(inflation):
    rng = np.random.default_rng(3)
    sensor = Sensor(cells=(20, 16), resolution=0.25, inflation=inflation)
    for _ in range(5):
        world = random_world(rng)
        centre = rng.uniform(-0.5, 0.5, 2)
        observation = sensor.observe(world, centre, heading=0.0)
        points = centre + rng.uniform([-2.5, -2.0], [2.5, 2.0], (20000, 2))
        covered = points[world.signed_distance(points) <= inflation]
        assert len(covered) > 100
        assert all(observation.occupied_at(p) for p in covered)


@pytest.mark.parametrize("inflation", [0.0, 0.17])
def test_a_cell_is_occupied_exactly_when_its_square_meets_the_inflated_obstacles(inflation):
    rng = np.random.default_rng(4)
    r = 0.25
    sensor = Sensor(cells=(12, 10), resolution=r, inflation=inflation)
    world = random_world(rng)
    centre = np.array([0.1, -0.2])
    occupancy = sensor.observe(world, centre, heading=0.0).occupancy
    offsets = np.linspace(-r / 2, r / 2, 11)  # the closed square, spacing r/10
    square = np.stack(np.meshgrid(offsets, offsets, indexing="ij"), -1).reshape(-1, 2)
    xs, ys = centre[0] + cell_centres(12, r), centre[1] + cell_centres(10, r)
    slack = r / 10 * np.sqrt(2) / 2  # sampled minimum minus the true one is at most this
    decided = 0
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            sampled = world.signed_distance(square + np.array([x, y])).min()
            if sampled <= inflation:
                assert occupancy[i, j], (i, j)
                decided += 1
            elif sampled > inflation + slack:
                assert not occupancy[i, j], (i, j)
                decided += 1
    assert decided >= 110 and occupancy.any() and not occupancy.all()


def test_grid_frame_follows_the_library_convention():
    sensor = Sensor(cells=(8, 6), resolution=0.5)
    world = World(rectangles=[[1.1, 0.6, 1.4, 0.9]])  # inside the cell [1, 1.5] × [0.5, 1.0]
    observation = sensor.observe(world, np.array([0.0, 0.0]), heading=0.0)
    assert observation.origin == (-2.0, -1.5)
    assert np.argwhere(observation.occupancy).tolist() == [[6, 4]]  # ix = (1 + 2)/0.5, iy = (0.5 + 1.5)/0.5
    assert observation.cell_of(np.array([1.2, 0.7])) == (6, 4)
    shifted = sensor.observe(world, np.array([-0.5, -0.5]), heading=0.0)  # robot-centred: cells move with it
    assert np.argwhere(shifted.occupancy).tolist() == [[7, 5]]
    touching = sensor.observe(world, np.array([0.1, 0.0]), heading=0.0)  # closed squares: the edge x = 1 counts
    assert np.argwhere(touching.occupancy).tolist() == [[5, 4], [6, 4]]
    assert shifted.cell_of(np.array([5.0, 0.0])) is None


def test_cells_outside_the_field_of_view_are_unknown_and_occupied():
    sensor = Sensor(cells=(20, 20), resolution=0.2, fov_deg=90.0, near_field_m=0.5)
    observation = sensor.observe(World(), np.zeros(2), heading=0.0)
    x = cell_centres(20, 0.2)[:, None] + 0 * cell_centres(20, 0.2)[None, :]
    y = 0 * x + cell_centres(20, 0.2)[None, :]
    distance, bearing = np.hypot(x, y), np.abs(np.arctan2(y, x))
    assert np.all(~observation.occupancy[(bearing <= np.pi / 4) | (distance <= 0.5)])  # seen: the empty world
    assert np.all(observation.occupancy[(bearing > np.pi / 4 + 1e-9) & (distance > 0.5)])  # unseen: occupied
    behind = sensor.observe(World(), np.zeros(2), heading=np.pi)
    assert not behind.occupancy[0, 10] and behind.occupancy[-1, 10]


def test_bad_sensors_are_refused():
    with pytest.raises(SensorError, match="resolution"):
        Sensor(cells=(8, 8), resolution=0.0)
    with pytest.raises(SensorError, match="fov_deg"):
        Sensor(cells=(8, 8), resolution=0.1, fov_deg=400)


@pytest.mark.parametrize("cells", [(24, 24), (11, 9)])
def test_a_world_aligned_window_keeps_its_cell_edges_on_the_lattice(cells):
    # Two observations from nearby poses mark the same world cells: the raster no longer
    # jitters with the robot, which robot-centred windows do by up to a cell.
    r = 0.25
    rng = np.random.default_rng(5)
    world = World(discs=[[0.31, -0.17, 0.37]], rectangles=[[-0.52, 0.21, -0.13, 0.44]])
    aligned = Sensor(cells=cells, resolution=r, align="world")
    centred = Sensor(cells=cells, resolution=r)
    marked: dict[str, list[set[tuple[int, int]]]] = {"world": [], "robot": []}
    for position in rng.uniform(-0.4, 0.4, (6, 2)):
        for name, sensor in (("world", aligned), ("robot", centred)):
            observation = sensor.observe(world, position, heading=0.0)
            if name == "world":
                assert np.all(np.abs(observation.centre - position) <= r / 2 + 1e-12)
                corner = observation.centre + np.array(observation.origin)
                np.testing.assert_allclose(corner / r, np.round(corner / r), atol=1e-9)
            x0, y0 = observation.centre + np.array(observation.origin)
            i, j = np.nonzero(observation.occupancy)
            # world cell indices of the occupied cells inside the region every window covers
            xs, ys = x0 + (i + 0.5) * r, y0 + (j + 0.5) * r
            inner = (np.abs(xs) < 0.55) & (np.abs(ys) < 0.55)
            world_cells = zip(np.round((xs[inner] - r / 2) / r), np.round((ys[inner] - r / 2) / r), strict=True)
            marked[name].append({(int(a), int(b)) for a, b in world_cells})
    assert all(cells_seen == marked["world"][0] for cells_seen in marked["world"])
    assert marked["world"][0]  # the check looked at some obstacle
    assert len({frozenset(s) for s in marked["robot"]}) > 1  # robot-centred windows do differ


def test_an_unknown_alignment_is_refused_by_name():
    with pytest.raises(SensorError, match="sensor.align must be one of robot, world"):
        Sensor(cells=(4, 4), resolution=0.5, align="map")
