"""Filters in constructed scenes: the ECBF, the Dubins SDF-CBF and the oracle keep the robot off a
wall the nominal controller drives into; ORN-CBF keeps what it guarantees; the ECBF's terms
match finite differences."""

import itertools
import math

import numpy as np
import pytest

from orncbf.checkpoints.load import load_checkpoint
from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.evaluation import DubinsSDFCBF, ExponentialCBF, NoFilter
from orncbf.evaluation.learned import LearnedCBF, ModelPayloads
from orncbf.evaluation.metrics import guarded_entries
from orncbf.evaluation.oracle import OracleCBF
from orncbf.evaluation.sdf_filters import bilinear_cross_derivative, observed_sdf
from orncbf.sim import Scenario, Sensor, World, nominal_controller, simulate
from orncbf.solver_settings import SolverSettings
from tests.orncbf.evaluation_checkpoints import small_checkpoint

WALL = World(rectangles=[[4.0, -20.0, 5.0, 20.0]])  # the goal (8, 0) lies behind it
COARSE = SolverSettings(accuracy="high", tolerance=1e-3, window=0.5, max_time=20.0, patch=(8, 8))


def run(dynamics, safety_filter, sensor, sensor_rate, time_limit):
    start = np.array([0.0, 0.0, 1.5, 0.0]) if isinstance(dynamics, DoubleIntegrator2D) else np.zeros(3)
    scenario = Scenario(WALL, start, np.array([8.0, 0.0]), time_limit, 0.3)
    return simulate(scenario, dynamics, nominal_controller(dynamics), safety_filter, sensor, sensor_rate=sensor_rate)


def test_double_integrator_ecbf_and_oracle_stop_before_the_wall_and_no_filter_hits_it():
    dynamics = DoubleIntegrator2D()
    sensor = Sensor((16, 16), 0.375)
    none = run(dynamics, NoFilter(dynamics), sensor, 5.0, 8.0)
    assert none.outcome == "collision" and none.states[-1][0] == pytest.approx(4.0, abs=0.02)
    ecbf = run(dynamics, ExponentialCBF(dynamics, (1.0, 2.0)), sensor, 5.0, 8.0)
    oracle = run(dynamics, OracleCBF(dynamics, (16, 16), 0.375, (7, 7), COARSE, alpha=0.7), sensor, 2.0, 8.0)
    for trajectory in (ecbf, oracle):
        assert trajectory.outcome == "timeout"  # held in front of the wall, never reaching the goal behind it
        assert 0.0 < trajectory.clearance.min() < 1.0
        assert abs(trajectory.states[-1][2]) < 0.1  # stopped
        assert trajectory.intervened.mean() > 0.3


def test_dubins_sdf_cbf_and_oracle_turn_away_from_the_wall_and_no_filter_hits_it():
    dynamics = DubinsCar()
    sensor = Sensor((30, 30), 0.2)
    none = run(dynamics, NoFilter(dynamics), sensor, 20.0, 10.0)
    assert none.outcome == "collision" and none.times[-1] == pytest.approx(4.0, abs=0.01)
    sdf_cbf = run(dynamics, DubinsSDFCBF(dynamics, alpha=2.6), sensor, 20.0, 10.0)
    oracle = run(dynamics, OracleCBF(dynamics, (30, 30), 0.2, (18,), COARSE, alpha=2.6), sensor, 2.0, 10.0)
    for trajectory in (sdf_cbf, oracle):
        assert trajectory.outcome == "timeout" and trajectory.clearance.min() > 0.0
        assert np.abs(trajectory.states[:, 2]).max() > 1.0  # it turned


def test_dubins_first_order_sdf_barrier_would_be_degenerate():
    """Why the SDF-CBF is heading-aware: ∂d/∂θ = 0, so the turning term is what gives L_g h ≠ 0."""
    dynamics = DubinsCar()
    sdf_cbf = DubinsSDFCBF(dynamics, alpha=2.6)
    sdf_cbf.observe(Sensor((30, 30), 0.2).observe(WALL, np.array([2.5, 0.0]), 0.0))
    field = observed_sdf(Sensor((30, 30), 0.2).observe(WALL, np.array([2.5, 0.0]), 0.0))
    for heading in (0.0, 0.4, -1.0):
        h, gradient = sdf_cbf.value_and_gradient(np.array([0.0, 0.1, heading]))
        d = field.at(0.0, 0.1)[0]
        assert h == pytest.approx(d - dynamics.turning_radius * (1 - abs(math.sin(heading))), abs=1e-9)
        lateral_sign = -np.sign(heading) if heading else 1.0  # sgn(n·e⊥) with n = +x; sgn(0) := +1
        assert gradient[2] == pytest.approx(-dynamics.turning_radius * math.cos(heading) * lateral_sign)
    h, gradient = sdf_cbf.value_and_gradient(np.array([0.0, 0.1, math.pi]))  # driving away: h = d, no turn term
    assert gradient[2] == 0.0 and h == pytest.approx(field.at(0.0, 0.1)[0])


def test_ecbf_curvature_term_is_the_derivative_of_the_bilinear_gradient():
    rng = np.random.default_rng(0)
    world = World(discs=[[1.0, 0.7, 0.6], [-1.2, -0.4, 0.4]])
    field = observed_sdf(Sensor((24, 24), 0.25).observe(world, np.zeros(2), 0.0))
    checked = 0
    for px, py in rng.uniform(-2.5, 2.5, (200, 2)):
        u = (np.array([px, py]) - field.grid.origin) / 0.25 - 0.5
        t = u - np.floor(u)
        if not (0.05 < t[0] < 0.95 and 0.05 < t[1] < 0.95):
            continue  # keep the finite difference inside one cell
        step = 1e-5
        d_dx_up = field.at(px, py + step)[1]
        d_dx_down = field.at(px, py - step)[1]
        assert bilinear_cross_derivative(field, px, py) == pytest.approx((d_dx_up - d_dx_down) / (2 * step), abs=1e-6)
        checked += 1
    assert checked > 100


def observation_windows(trajectory):
    ticks = [*trajectory.observation_ticks.tolist(), len(trajectory.times)]
    return list(itertools.pairwise(ticks))


@pytest.mark.parametrize("seed", [0, 1])
def test_orn_cbf_never_enters_an_observed_obstacle_while_its_constraint_holds(tmp_path, seed):
    """What ORN-CBF guarantees for any weights: h = d̂ − softplus(z) ≤ d̂ ≤ 0 in every observed
    occupied cell, so {h ≥ 0} holds no observed obstacle; and while the observation is fixed and
    every QP is feasible, ḣ ≥ −k·h keeps h ≥ 0 up to the O(dt²) of a discrete filter — so
    the robot cannot step into an observed obstacle. It promises nothing once a QP is infeasible
    (an untrained model's CBF often is) or when a new observation starts with h < 0."""
    dynamics = DoubleIntegrator2D()
    checkpoint = small_checkpoint(tmp_path / "orn", "double_integrator_2d", "orn", cells=16, resolution=0.25, seed=seed)
    orn = LearnedCBF("orn", dynamics, ModelPayloads(load_checkpoint(checkpoint).model), alpha=0.7)
    rng = np.random.default_rng(seed)
    world = World(discs=np.column_stack([rng.uniform(1.5, 8, 12), rng.uniform(-2, 2, 12), rng.uniform(0.2, 0.6, 12)]))
    sensor = Sensor((16, 16), 0.25)
    scenario = Scenario(world, np.zeros(4), np.array([10.0, 0.0]), 6.0, 0.3)
    trajectory = simulate(scenario, dynamics, nominal_controller(dynamics), orn, sensor, sensor_rate=5.0)

    # structural: h ≤ 0 at random points of every occupied cell of the first observation
    observation = sensor.observe(world, np.zeros(2), 0.0)
    orn.observe(observation)
    cells = np.argwhere(observation.occupancy)
    points = (cells + rng.uniform(0, 1, cells.shape)) * 0.25 + observation.origin
    for point in points:
        h, _ = orn._safety.cbf.value_and_gradient(np.array([*point, *rng.uniform(-2, 2, 2)]))  # type: ignore[union-attr]
        assert h <= 0.0

    clean = 0
    for first, stop in observation_windows(trajectory):
        if trajectory.h[first] >= 0 and trajectory.feasible[first:stop].all():
            clean += 1
            assert trajectory.h[first:stop].min() >= -1e-3
    assert guarded_entries(trajectory) == 0
    assert clean >= 1 and trajectory.intervened.mean() > 0.3
