"""HJ solves against value functions derived in closed form, and the solver's invariants.

Closed forms for a straight wall, obstacle x ≥ w, d(x) the (conservative) SDF:
- Dubins car (speed v, turn rate ω̄, radius R = v/ω̄): heading θ with cos θ > 0 moves
  toward the wall; the best escape turns at full rate to the nearer wall-parallel
  heading, travelling R(1 − |sin θ|) toward the wall meanwhile. So
  V = d − R(1 − |sin θ|) if cos θ > 0, else V = d.
- Double integrator (a_max): braking from vx > 0 takes vx² / (2 a_max), so
  V = d − max(vx, 0)² / (2 a_max), independent of vy.
"""

import dataclasses

import numpy as np
import pytest

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.reachability import ReachabilitySolver, SolverSettings, solver_for
from orncbf.sdf import signed_distance


def wall(cells, from_index):
    occupancy = np.zeros((cells, cells), dtype=bool)
    occupancy[from_index:, :] = True
    return occupancy


def dubins_wall_value(grid, failure, radius):
    theta = grid.states()[..., 2]
    return np.where(np.cos(theta) > 0, failure - radius * (1 - np.abs(np.sin(theta))), failure)


def double_integrator_wall_value(grid, failure, max_acceleration):
    vx = grid.states()[..., 2]
    return failure - np.maximum(vx, 0) ** 2 / (2 * max_acceleration)


@pytest.fixture(scope="module")
def dubins_case():
    car, r, n = DubinsCar(), 0.25, 24
    grid = StateGrid.for_costmap(car, (n, n, 16), r)
    solver = ReachabilitySolver(car, grid, SolverSettings(accuracy="high", tolerance=1e-4, patch=(8, 8)))
    sdf = signed_distance(wall(n, 19), r)
    return car, grid, solver, sdf, solver.solve(sdf)


@pytest.fixture(scope="module")
def double_integrator_case():
    robot, r, n = DoubleIntegrator2D(), 0.375, 16
    grid = StateGrid.for_costmap(robot, (n, n, 9, 9), r)
    solver = ReachabilitySolver(robot, grid, SolverSettings(accuracy="high", tolerance=1e-4, patch=(8, 8)))
    sdf = signed_distance(wall(n, 13), r)
    return robot, grid, solver, sdf, solver.solve(sdf)


def test_dubins_wall_matches_the_closed_form_within_grid_spacing(dubins_case):
    car, grid, solver, sdf, result = dubins_case
    assert result.converged and result.last_delta < 1e-4 and result.final_time < 0
    expected = dubins_wall_value(grid, solver.failure_function(sdf), car.turning_radius)
    error = np.abs(result.value - expected)[solver.patch_slices]
    assert error.max() < 0.5 * grid.resolution
    assert error.mean() < 0.15 * grid.resolution


def test_double_integrator_wall_matches_the_closed_form_within_grid_spacing(double_integrator_case):
    robot, grid, solver, sdf, result = double_integrator_case
    assert result.converged
    expected = double_integrator_wall_value(grid, solver.failure_function(sdf), robot.max_acceleration)
    error = np.abs(result.value - expected)[solver.patch_slices]
    assert error.max() < 0.5 * grid.resolution
    assert error.mean() < 0.15 * grid.resolution


@pytest.mark.parametrize("case", ["dubins_case", "double_integrator_case"])
def test_value_never_exceeds_the_failure_function(case, request):
    _, _, solver, sdf, result = request.getfixturevalue(case)
    assert np.all(result.value <= solver.failure_function(sdf) + 1e-6)


def test_value_equals_failure_where_no_obstacle_can_be_reached(dubins_case, double_integrator_case):
    # Moving away from the wall (cos θ ≤ 0; vx ≤ 0), the distance never shrinks: V = F.
    _, grid, solver, sdf, result = dubins_case
    away = (np.cos(grid.states()[..., 2]) < -0.2)[solver.patch_slices]
    np.testing.assert_allclose(
        result.value[solver.patch_slices][away], solver.failure_function(sdf)[solver.patch_slices][away], atol=2e-3
    )
    _, grid, solver, sdf, result = double_integrator_case
    away = (grid.states()[..., 2] <= 0)[solver.patch_slices]
    np.testing.assert_allclose(
        result.value[solver.patch_slices][away], solver.failure_function(sdf)[solver.patch_slices][away], atol=2e-3
    )


def test_free_space_value_is_the_failure_function():
    car = DubinsCar()
    grid = StateGrid.for_costmap(car, (12, 12, 8), 0.25)
    solver = ReachabilitySolver(car, grid, SolverSettings(accuracy="low", patch=(4, 4)))
    sdf = signed_distance(np.zeros((12, 12), bool), 0.25)
    result = solver.solve(sdf)
    assert result.converged and result.final_time == pytest.approx(-solver.window)
    np.testing.assert_array_equal(result.value, solver.failure_function(sdf))


def test_solves_are_deterministic_and_compile_once(dubins_case):
    _, _, solver, sdf, result = dubins_case
    again = solver.solve(sdf)
    np.testing.assert_array_equal(again.value, result.value)
    other = signed_distance(np.rot90(wall(24, 17)), solver.grid.resolution)
    solver.solve(other)
    assert solver._advance._cache_size() == 1  # a new costmap is new data, not a new program


def test_unconverged_solves_are_flagged():
    car = DubinsCar()
    grid = StateGrid.for_costmap(car, (16, 16, 8), 0.25)
    settings = SolverSettings(accuracy="low", tolerance=1e-6, window=0.5, max_time=1.0, patch=(4, 4))
    result = ReachabilitySolver(car, grid, settings).solve(signed_distance(wall(16, 11), 0.25))
    assert not result.converged and result.last_delta >= 1e-6
    assert -1.0 - ReachabilitySolver(car, grid, settings).time_step < result.final_time <= -1.0


def test_batched_solves_match_single_solves():
    car = DubinsCar()
    grid = StateGrid.for_costmap(car, (16, 16, 8), 0.25)
    solver = ReachabilitySolver(car, grid, SolverSettings(accuracy="medium", tolerance=1e-3, patch=(4, 4)))
    # Converging costmaps: on chaotic, doomed ones the ~1e-7 kernel differences grow over many windows.
    sdfs = np.stack([signed_distance(np.rot90(wall(16, 12 + k), k), 0.25) for k in range(3)])
    batch = solver.solve_batch(sdfs)
    for sdf, batched in zip(sdfs, batch, strict=True):
        single = solver.solve(sdf)
        assert batched.converged == single.converged and batched.final_time == single.final_time
        np.testing.assert_allclose(batched.value, single.value, atol=1e-5)


def test_solver_for_reuses_one_compiled_solver_per_configuration():
    settings = SolverSettings(accuracy="low", patch=(4, 4))
    first = solver_for(DubinsCar(), (12, 12, 8), 0.25, settings)
    assert solver_for(DubinsCar(), (12, 12, 8), 0.25, settings) is first
    assert solver_for(DubinsCar(speed=2.0), (12, 12, 8), 0.25, settings) is not first


def test_settings_are_validated():
    with pytest.raises(ValueError, match="solver.accuracy must be one of"):
        SolverSettings(accuracy="ultra")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="solver.tolerance must be > 0"):
        SolverSettings(tolerance=0)
    with pytest.raises(ValueError, match="solver.upwind must be one of"):
        SolverSettings(upwind="weno")  # type: ignore[arg-type]
    car = DubinsCar()
    solver = ReachabilitySolver(car, StateGrid.for_costmap(car, (8, 8, 4), 0.5), SolverSettings(patch=(2, 2)))
    with pytest.raises(ValueError, match="the grid needs \\(8, 8\\)"):
        solver.failure_function(np.zeros((9, 9)))


def test_position_boundary_settings_are_validated():
    with pytest.raises(ValueError, match="solver.position_boundary must be one of"):
        SolverSettings(position_boundary="mirror")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="solver.position_boundary='constant' needs upwind='orncbf'"):
        SolverSettings(position_boundary="constant", upwind="hj_reachability")
    with pytest.raises(ValueError, match="accuracy='high'"):
        SolverSettings(position_boundary="along_failure", accuracy="low")


def test_the_boundary_along_failure_is_hj_s_where_v_minus_f_is_constant_outwards(double_integrator_case):
    # Along the wall's normal V − F does not vary (V = d − vx²/2), and along the wall neither does
    # anything: extending V by F's steps (hj's extrapolation of F) is hj's extrapolation of V.
    robot, grid, solver, sdf, result = double_integrator_case
    settings = dataclasses.replace(solver.settings, position_boundary="along_failure")
    along = ReachabilitySolver(robot, grid, settings).solve(sdf)
    assert along.converged and along.final_time == result.final_time
    np.testing.assert_allclose(along.value[solver.patch_slices], result.value[solver.patch_slices], atol=1e-4)
    np.testing.assert_allclose(along.value, result.value, atol=1e-3)  # (measured 3e-5 and 1.6e-4)


def test_constant_edges_stop_the_runaway_of_negative_values_at_the_edges():
    # Trees cut by the grid's edges: moving out, hj's extrapolation away from zero pushes a negative
    # edge value further down every step (V far below any F); repeating the edge value cannot.
    robot, r, n = DoubleIntegrator2D(), 0.375, 16
    grid = StateGrid.for_costmap(robot, (n, n, 9, 9), r)
    occupancy = np.zeros((n, n), dtype=bool)
    occupancy[12:, :3] = True
    occupancy[:2, 7:10] = True
    sdf = signed_distance(occupancy, r)
    lowest = {}
    for boundary in ("away_from_zero", "constant"):
        settings = SolverSettings(tolerance=1e-4, max_time=6.0, patch=(8, 8), position_boundary=boundary)
        lowest[boundary] = ReachabilitySolver(robot, grid, settings).solve(sdf).value.min()
    assert lowest["away_from_zero"] < sdf.min() - 1.0
    assert lowest["constant"] >= sdf.min() - 1e-3


# A straight wall is invariant along y, so a grid 4 cells wide in y (and 3 nodes in vy) holds the
# whole problem, and the nodes go where the error comes from: the heading and velocity spacing.
# There the solve is within 0.12 cell of the closed form and never above it (measured: Dubins
# -0.025 m on 32 headings, double integrator -0.043 m on 17 velocities, both 0 above); a solver
# with 5 % too much control authority is optimistic by +0.066 m on both, which is unsafe.
def thin_wall_case(dynamics, shape, resolution):
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    patch = (shape[0] // 3 if shape[0] % 3 == 0 else shape[0] // 2, 2)
    solver = ReachabilitySolver(dynamics, grid, SolverSettings(accuracy="high", tolerance=1e-4, patch=patch))
    occupancy = np.zeros(shape[:2], dtype=bool)
    occupancy[int(0.8 * shape[0]) :, :] = True
    sdf = signed_distance(occupancy, resolution)
    failure = solver.failure_function(sdf)
    if isinstance(dynamics, DubinsCar):
        expected = dubins_wall_value(grid, failure, dynamics.turning_radius)
    else:
        expected = double_integrator_wall_value(grid, failure, dynamics.max_acceleration)
    result = solver.solve(sdf)
    assert result.converged
    return grid, (result.value - expected)[solver.patch_slices]


@pytest.fixture(scope="module")
def fine_heading_dubins_error():
    return thin_wall_case(DubinsCar(), (24, 4, 32), 0.25)


@pytest.fixture(scope="module")
def fine_velocity_double_integrator_error():
    return thin_wall_case(DoubleIntegrator2D(), (16, 4, 17, 3), 0.375)


@pytest.mark.parametrize("case", ["fine_heading_dubins_error", "fine_velocity_double_integrator_error"])
def test_the_solve_is_close_to_the_closed_form_and_never_above_it(case, request):
    grid, error = request.getfixturevalue(case)
    assert error.max() <= 0.01 * grid.resolution, "the solve is optimistic: V above the exact value is unsafe"
    assert error.min() > -0.15 * grid.resolution


def test_dubins_error_shrinks_with_the_grid_on_a_thin_wall(fine_heading_dubins_error):
    """The light version of the slow test below: halving the cell and heading spacing."""
    grid, fine = fine_heading_dubins_error
    _, coarse = thin_wall_case(DubinsCar(), (12, 4, 16), 2 * grid.resolution)
    assert np.abs(fine).max() < 0.5 * np.abs(coarse).max()


@pytest.mark.slow  # covered in the default run by the thin-wall version above
def test_dubins_error_shrinks_with_the_grid():
    car = DubinsCar()
    errors = []
    for r, n, nt in [(0.25, 24, 16), (0.125, 48, 32)]:
        grid = StateGrid.for_costmap(car, (n, n, nt), r)
        solver = ReachabilitySolver(car, grid, SolverSettings(accuracy="high", tolerance=1e-4, patch=(n // 3, n // 3)))
        sdf = signed_distance(wall(n, int(0.8 * n)), r)
        expected = dubins_wall_value(grid, solver.failure_function(sdf), car.turning_radius)
        errors.append(
            np.abs(solver.solve(sdf).value - expected)[central_patch_slices(grid.shape, solver.settings.patch)].max()
        )
    assert errors[1] < 0.5 * errors[0]


@pytest.mark.parametrize(
    ("accuracy", "upwind"),
    [("low", "orncbf"), ("medium", "orncbf"), ("high", "orncbf"), ("high", "hj_reachability"), ("very_high", "orncbf")],
)
@pytest.mark.parametrize(
    ("dynamics", "shape", "r"), [(DubinsCar(), (12, 12, 8), 0.25), (DoubleIntegrator2D(), (10, 10, 5, 5), 0.4)]
)
def test_fused_steps_equal_hj_reachability_step(dynamics, shape, r, accuracy, upwind):
    """The fused integrator is hj_reachability's scheme: compare with `hj.step` and a min(V, F) closure."""
    import dataclasses

    import hj_reachability as hj
    import jax.numpy as jnp

    from tests.orncbf.reference_hj_dynamics import HJDynamics

    grid = StateGrid.for_costmap(dynamics, shape, r)
    settings = SolverSettings(accuracy=accuracy, window=0.5, patch=(4, 4), upwind=upwind)
    solver = ReachabilitySolver(dynamics, grid, settings)
    assert solver.integrator.sliced_weno3 == (accuracy == "high" and upwind == "orncbf")
    occupancy = wall(shape[0], shape[0] - 3)
    occupancy[2, 1] = True
    failure = jnp.asarray(solver.failure_function(signed_distance(occupancy, r)))
    hj_settings = dataclasses.replace(solver.settings.to_hj(), value_postprocessor=lambda t, v: jnp.minimum(v, failure))
    hj_time, _ = hj.time_integration.euler_step(
        hj_settings, HJDynamics(dynamics), grid.to_hj(), 0.0, failure, max_time_step=-10.0
    )
    assert solver.time_step == pytest.approx(-float(hj_time), rel=1e-6)
    ours, theirs = failure, failure
    for _ in range(3):
        ours, _ = solver._advance(ours, failure, jnp.int32(solver.steps_per_window))
    target = -3 * solver.window
    theirs = hj.step(hj_settings, HJDynamics(dynamics), grid.to_hj(), 0.0, failure, target, progress_bar=False)
    assert float(jnp.abs(ours - failure).max()) > 0.05  # the test exercises real dynamics
    np.testing.assert_allclose(np.asarray(ours), np.asarray(theirs), atol=2e-5)
