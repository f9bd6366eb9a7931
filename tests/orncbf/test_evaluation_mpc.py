"""SDF-MPC and DCBF-MPC on constructed scenes: a wall ahead, the plan keeps d̂ ≥ margin (or the
DCBF condition) at every predicted step, warm and cold starts agree, a failed solve falls back
to the previous plan and is counted; the method names and their validation."""

import numpy as np
import pytest

pytest.importorskip("casadi")

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.evaluation import EvaluationError, NoFilter, validate_filters
from orncbf.evaluation.dcbf_mpc import DCBFMPC
from orncbf.evaluation.methods import parse_label, run_labels, split_method
from orncbf.evaluation.sdf_filters import observed_sdf
from orncbf.evaluation.sdf_mpc import SDFMPC, MPCSettings, PlannerError
from orncbf.sim import HeadingController, Scenario, Sensor, World, simulate
from schemas.evaluation import EvaluationSpecError, parse_evaluation_spec

DUBINS = DubinsCar()  # 1 m/s, |ω| ≤ 0.5 rad/s: turning radius 2 m
SENSOR = Sensor((30, 30), 0.2)
WALL = World(rectangles=[[2.6, -1.0, 3.0, 0.3]])  # 2.6 m ahead, its upper end at y = 0.3
GOAL = np.array([4.5, 0.0])  # behind the wall, beside its upper end


def settings(**overrides):
    """A CPU-time budget no loaded test machine runs out of: these tests check plans, not speed."""
    return MPCSettings(**{"max_solve_s": 5.0, "max_iter": 300, **overrides})


def recording(kind):
    """The planner `kind`, keeping every successful plan with the d̂ and frame it was solved in."""

    class Recording(kind):
        def reset(self):
            super().reset()
            self.plans = []

        def observe(self, observation):
            super().observe(observation)
            self.field, self.frame = observed_sdf(observation), observation.centre

        def solve(self, state, goal, now=0.0, warm=True):
            plan = super().solve(state, goal, now, warm)
            if plan.success:
                self.plans.append((plan, self.field, self.frame))
            return plan

    return Recording


def d_hat(field, frame, positions):
    """d̂ by the numpy bilinear field the filters use (not the CasADi interpolant under test)."""
    return np.array([field.at(*(p - frame))[0] for p in positions])


def run(planner, time_limit=15.0):
    scenario = Scenario(WALL, np.zeros(3), GOAL, time_limit, 0.3)
    return simulate(scenario, DUBINS, planner, NoFilter(DUBINS), SENSOR, filter_rate=200.0, sensor_rate=20.0)


def test_sdf_mpc_keeps_the_margin_at_every_predicted_step_and_reaches_the_goal_behind_the_wall():
    assert run(HeadingController(DUBINS)).outcome == "collision"  # the obstacle-blind controller hits the wall
    planner = recording(SDFMPC)(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=20, margin=0.1))
    trajectory = run(planner)
    assert trajectory.outcome == "reached" and trajectory.clearance.min() > 0.1
    assert np.abs(trajectory.states[:, 1]).max() > 0.5  # it went round the wall's end
    assert len(planner.plans) > 40
    for plan, field, frame in planner.plans:
        assert d_hat(field, frame, plan.states[1:, :2]).min() >= 0.1 - 1e-4
    statistics = planner.statistics()
    assert statistics["solves"] == len(planner.plans) + statistics["fallbacks"]
    assert np.abs(trajectory.control).max() <= 0.5 + 1e-9
    # replanned at 20 Hz, ω_0 held in between
    assert statistics["solves"] == -(-len(trajectory.times) // 10)
    assert np.all(trajectory.control[1:10] == trajectory.control[0])


def test_a_short_horizon_sees_the_wall_too_late():
    """N = 10 looks 1 m ahead; turning past the wall's end takes ~1.6 m at the 2 m turning radius."""
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=10))
    trajectory = run(planner)
    assert trajectory.outcome == "collision"
    assert planner.statistics()["fallbacks"] > 0


def test_dcbf_mpc_keeps_the_discrete_cbf_condition_along_every_plan():
    gamma, margin = 0.3, 0.1
    planner = recording(DCBFMPC)(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=20, gamma=gamma))
    run(planner, time_limit=3.0)
    assert len(planner.plans) > 20
    for plan, field, frame in planner.plans:
        h = d_hat(field, frame, plan.states[:, :2]) - margin
        assert np.all(h[1:] >= (1 - gamma) * h[:-1] - 1e-4)


def test_warm_start_gives_the_cold_start_solution():
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=15))
    planner.observe(SENSOR.observe(WALL, np.zeros(2), 0.0))
    first = planner(np.zeros(3), GOAL)  # the first replan: a cold solve, kept as the plan
    assert planner.statistics()["fallbacks"] == 0
    later = np.array([0.05, 0.0, 0.0])  # 0.05 s on, where the next replan starts
    warm = planner.solve(later, GOAL, now=0.05, warm=True)
    cold = planner.solve(later, GOAL, now=0.05, warm=False)
    assert warm.success and cold.success
    np.testing.assert_allclose(warm.controls, cold.controls, atol=1e-4)
    np.testing.assert_allclose(warm.states, cold.states, atol=1e-4)
    assert first[0] == pytest.approx(cold.controls[0], abs=0.05)


def test_an_infeasible_start_falls_back_to_the_previous_plan_and_is_counted():
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=10), control_rate=200.0)
    planner.observe(SENSOR.observe(World(), np.zeros(2), 0.0))
    for _ in range(10):
        planner(np.zeros(3), np.array([2.0, 2.0]))  # a free window: one good plan, turning left
    good = planner._plan
    assert good is not None and planner.fallbacks == 0 and good.controls[1] > 0.1
    blocked = World(rectangles=[[0.3, -3.0, 0.6, 3.0]])  # a wall 0.3 m ahead: no turn clears it
    planner.observe(SENSOR.observe(blocked, np.zeros(2), 0.05))
    u = planner(np.zeros(3), np.array([2.0, 2.0]))
    statistics = planner.statistics()
    assert statistics["fallbacks"] == 1 and statistics["solves"] == 2
    assert u[0] == pytest.approx(good.control_at(0.05, 0.1))  # the previous plan, shifted to now
    planner.reset()
    planner.observe(SENSOR.observe(blocked, np.zeros(2), 0.0))
    assert planner(np.zeros(3), np.array([2.0, 2.0]))[0] == 0.0  # no plan yet: straight on
    assert planner.statistics()["fallbacks"] == 1


def test_a_replan_past_its_cpu_budget_is_a_counted_timeout():
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, MPCSettings(horizon=10, max_solve_s=1e-5))
    planner.observe(SENSOR.observe(WALL, np.zeros(2), 0.0))
    planner(np.zeros(3), GOAL)
    statistics = planner.statistics()
    assert statistics["timeouts"] == 1 and statistics["fallbacks"] == 1 and planner.last_plan is None


def test_a_planner_refuses_another_grid_and_bad_settings():
    planner = SDFMPC(DUBINS, (30, 30), 0.2, MPCSettings(horizon=3))
    with pytest.raises(PlannerError, match="built for"):
        planner.observe(Sensor((20, 20), 0.2).observe(WALL, np.zeros(2), 0.0))
    with pytest.raises(PlannerError, match="horizon"):
        MPCSettings(horizon=0)
    with pytest.raises(PlannerError, match="dubins_car"):
        SDFMPC(DoubleIntegrator2D(), (30, 30), 0.2)


def test_method_names_labels_and_validation():
    assert split_method("orn+sdf_mpc") == ("orn", "sdf_mpc")
    assert split_method("dcbf_mpc") == ("none", "dcbf_mpc")
    assert split_method("sdf_cbf") == ("sdf_cbf", None)
    labels = run_labels(["orn+sdf_mpc", "none", "dcbf_mpc"], [5, 10])
    assert labels == ("orn+sdf_mpc@N5", "orn+sdf_mpc@N10", "none", "dcbf_mpc@N5", "dcbf_mpc@N10")
    assert run_labels(labels, [5, 10]) == labels  # idempotent
    assert parse_label("orn+sdf_mpc@N10") == ("orn+sdf_mpc", 10) and parse_label("none") == ("none", None)
    validate_filters(["sdf_mpc", "dcbf_mpc"], DUBINS, {})
    with pytest.raises(EvaluationError, match="plans for dubins_car"):
        validate_filters(["sdf_mpc"], DoubleIntegrator2D(), {})
    with pytest.raises(EvaluationError, match="checkpoint of variant 'orn'"):
        validate_filters(["orn+sdf_mpc"], DUBINS, {})
    with pytest.raises(EvaluationError, match="'ndf_mpc' is not a filter"):
        validate_filters(["ndf_mpc"], DUBINS, {})
    base = {"dynamics": {"name": "dubins_car"}, "sets": [{"name": "a", "count": 1}]}
    assert parse_evaluation_spec({**base, "mpc": {"horizons": [5, 20]}}).mpc.horizons == (5, 20)
    for horizons in ([0], [5, 5], []):
        with pytest.raises(EvaluationSpecError, match="mpc.horizons"):
            parse_evaluation_spec({**base, "mpc": {"horizons": horizons}})
