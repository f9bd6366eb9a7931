"""The MPC solve strategy (`orncbf.evaluation.mpc_solver`): the first-step screen refuses only
NLPs that IPOPT cannot solve and is counted as a fallback, the fast and reference presets find
plans of the same cost, a replan after a fallback tries one arc with the sides alternating, and the
options are validated."""

import numpy as np
import pytest

pytest.importorskip("casadi")

from orncbf.dynamics import DubinsCar
from orncbf.evaluation.dcbf_mpc import DCBFMPC
from orncbf.evaluation.mpc_solver import PRESETS, SolverOptions
from orncbf.evaluation.sdf_mpc import SCREENED, SDFMPC, MPCSettings
from orncbf.sdf import signed_distance
from orncbf.sim import Sensor, World

DUBINS = DubinsCar()  # 1 m/s, |ω| ≤ 0.5 rad/s
SENSOR = Sensor((30, 30), 0.2)
WALL_AHEAD = World(rectangles=[[0.3, -3.0, 0.6, 3.0]])  # 0.3 m ahead, too long to turn round
GOAL = np.array([2.0, 2.0])


def settings(preset="fast", **overrides):
    """A CPU budget no loaded test machine runs out of: these tests check plans, not speed."""
    return MPCSettings(**{"max_solve_s": 5.0, "max_iter": 300, "solver": SolverOptions.preset(preset), **overrides})


def test_neighbouring_sdf_nodes_differ_by_at_most_one_cell():
    """The screen's bound: d̂ is √2-Lipschitz because each partial derivative of the bilinear
    field is a difference of neighbouring nodes over r, at most 1."""
    rng = np.random.default_rng(0)
    for density in (0.05, 0.2, 0.5):
        occupancy = rng.random((30, 30)) < density
        values = signed_distance(occupancy, 0.2).astype(np.float64)
        steps = np.concatenate([np.abs(np.diff(values, axis=0)).ravel(), np.abs(np.diff(values, axis=1)).ravel()])
        assert steps.max() <= 0.2 + 1e-6


@pytest.mark.parametrize("kind", [SDFMPC, DCBFMPC])
def test_the_screen_refuses_only_replans_ipopt_cannot_solve(kind):
    """States at distances and headings to a wall, each solved by the screened planner and by
    the reference (IPOPT with restoration, three guesses): every screened state is one the
    reference fails too, and the states right at the wall, heading into it, are screened."""
    fast = kind(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=10))
    reference = kind(DUBINS, SENSOR.cells, SENSOR.resolution, settings("reference", horizon=10))
    screened = 0
    for gap in (0.08, 0.12, 0.16, 0.2, 0.3):
        observation = SENSOR.observe(WALL_AHEAD, np.zeros(2), 0.0)
        for planner in (fast, reference):
            planner.reset()
            planner.observe(observation)
        for heading in (-1.2, -0.6, 0.0, 0.6, 1.2):
            state = np.array([0.3 - gap, 0.0, heading])
            plan = fast.replan(state, GOAL, 0.0)
            if plan.status == SCREENED:
                screened += 1
                assert not reference.solve(state, GOAL, 0.0, warm=False).success
    assert screened >= 3
    statistics = fast.statistics()
    assert statistics["screened"] >= 1 and statistics["fallbacks"] >= statistics["screened"]


def test_a_screened_replan_falls_back_without_calling_ipopt():
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=10))
    calls = []
    attempt = planner._attempt
    planner._attempt = lambda *args: calls.append(args) or attempt(*args)
    planner.observe(SENSOR.observe(World(), np.zeros(2), 0.0))
    planner(np.zeros(3), GOAL)
    assert len(calls) == 1 and planner.fallbacks == 0
    planner.observe(SENSOR.observe(World(rectangles=[[0.05, -3.0, 0.5, 3.0]]), np.zeros(2), 0.05))
    for _ in range(10):
        u = planner(np.zeros(3), GOAL)  # the wall touches the car: no first step keeps the margin
    statistics = planner.statistics()
    assert len(calls) == 1 and statistics["screened"] == 1 and statistics["fallbacks"] == 1
    assert u[0] == pytest.approx(planner.last_plan.control_at(0.05, 0.1))  # the previous plan, shifted


def cost(plan, goal):
    return np.sum((plan.states[1:, :2] - goal) ** 2) + 0.1 * np.sum(plan.controls**2)  # MPCSettings' weights


@pytest.mark.parametrize("kind", [SDFMPC, DCBFMPC])
def test_the_fast_and_reference_presets_find_plans_of_the_same_cost(kind):
    """One replan sequence driving towards a wall's end: both presets warm-start from their own
    plans and succeed on the same replans with plans of the same cost (the NLP is not convex:
    where restoration, which `fast` turns off, moved the reference's first solve, the two
    local optima turn by different amounts at a cost within 0.1 %)."""
    wall = World(rectangles=[[2.6, -1.0, 3.0, 0.3]])  # far enough for DCBF-MPC's first plan
    goal = np.array([4.5, 0.0])
    presets = {name: kind(DUBINS, SENSOR.cells, SENSOR.resolution, settings(name, horizon=15)) for name in PRESETS}
    state = np.zeros(3)
    for k in range(12):
        observation = SENSOR.observe(wall, state[:2], 0.05 * k)
        plans = {}
        for name, planner in presets.items():
            planner.observe(observation)
            plans[name] = planner.replan(state, goal, 0.05 * k)
        assert plans["fast"].success == plans["reference"].success
        if plans["fast"].success:
            assert cost(plans["fast"], goal) == pytest.approx(cost(plans["reference"], goal), rel=1e-3)
        plan = presets["reference"].last_plan
        state = plan.states[0] + 0.5 * (plan.states[1] - plan.states[0])  # 0.05 s along the plan
    assert presets["fast"].statistics()["solves"] == 12
    assert presets["fast"].fallbacks == presets["reference"].fallbacks


def test_after_a_fallback_a_replan_tries_one_arc_alternating_sides():
    planner = SDFMPC(DUBINS, SENSOR.cells, SENSOR.resolution, settings(horizon=10))
    planner.observe(SENSOR.observe(World(), np.zeros(2), 0.0))
    planner(np.zeros(3), GOAL)
    tried = []
    attempt = planner._attempt

    def recorded(guess, multipliers, parameters, now):
        tried.append((float(guess[1][0]), multipliers is not None))
        return attempt(guess, multipliers, parameters, now)

    planner._attempt = recorded
    wall = World(rectangles=[[0.7, -3.0, 1.0, 3.0]])  # beyond the first step, within the horizon: not screened
    planner.observe(SENSOR.observe(wall, np.zeros(2), 0.05))
    per_replan = []
    for replan in range(3):
        tried.clear()
        planner.replan(np.zeros(3), GOAL, 0.05 * (replan + 1))
        per_replan.append(list(tried))
    assert planner.fallbacks == 3 and planner.screened == 0
    omega = DUBINS.max_turn_rate
    first_guess = per_replan[0][0]
    assert first_guess[1]  # the warm start carries the last plan's multipliers
    assert [turn for turn, _ in per_replan[0][1:]] == [omega, -omega]  # the first failure: both arcs
    assert [turn for turn, _ in per_replan[1][1:]] == [-omega]  # then one arc a replan, alternating
    assert [turn for turn, _ in per_replan[2][1:]] == [omega]


def test_the_reference_preset_is_the_first_version_and_options_are_checked():
    reference = SolverOptions.preset("reference")
    assert (reference.screen_first_step, reference.restoration, reference.warm_multipliers) == (False, True, False)
    assert reference.arcs_after_fallback == 2 and "ipopt.max_resto_iter" not in reference.ipopt(0.05, 100)
    fast = SolverOptions.preset("fast")
    assert fast == SolverOptions() and fast.ipopt(0.05, 100)["ipopt.max_resto_iter"] == 0
    assert MPCSettings().solver == fast
    with pytest.raises(ValueError, match="preset 'quick' is not one of reference, fast"):
        SolverOptions.preset("quick")
    with pytest.raises(ValueError, match="arcs_after_fallback must be 0, 1 or 2, got 3"):
        SolverOptions(arcs_after_fallback=3)
