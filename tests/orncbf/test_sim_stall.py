"""The stalled outcome: the LQR + ECBF deadlock in front of a wall ends as stalled, a robot that
creeps steadily or has not been slow for long enough does not, and one chattering in place does."""

import math

import numpy as np
import pytest

from orncbf.dynamics import DoubleIntegrator2D
from orncbf.evaluation import ExponentialCBF, NoFilter
from orncbf.sim import FilterStep, Scenario, Sensor, StallRule, World, nominal_controller, simulate

WALL = World(rectangles=[[4.0, -20.0, 5.0, 20.0]])  # across the line to the goal (8, 0)
OPEN = World(discs=np.zeros((0, 3)))
RULE = StallRule(speed=0.05, duration=3.0)


def run(dynamics, safety_filter, world, start, goal, time_limit, stall=RULE):
    scenario = Scenario(world, np.asarray(start, dtype=float), np.asarray(goal, dtype=float), time_limit, 0.3)
    return simulate(
        scenario, dynamics, nominal_controller(dynamics), safety_filter, Sensor((16, 16), 0.375), stall=stall
    )


def test_lqr_held_by_the_ecbf_in_front_of_a_wall_ends_stalled():
    dynamics = DoubleIntegrator2D()
    trajectory = run(dynamics, ExponentialCBF(dynamics), WALL, [0.0, 0.0, 1.5, 0.0], [8.0, 0.0], 30.0)
    assert trajectory.outcome == "stalled"
    end = trajectory.states[-1]
    assert trajectory.times[-1] < 20.0  # long before the time limit
    assert 3.0 < end[0] < 4.0 and trajectory.clearance.min() > 0.0  # resting in front of the wall
    assert math.hypot(end[0] - 8.0, end[1]) > 0.3
    window = round(3.0 * 200)
    assert math.dist(trajectory.states[-1, :2], trajectory.states[-1 - window, :2]) < 0.05 * 3.0
    # without a rule the same run holds there until the time limit
    held = run(dynamics, ExponentialCBF(dynamics), WALL, [0.0, 0.0, 1.5, 0.0], [8.0, 0.0], 30.0, stall=None)
    assert held.outcome == "timeout" and len(held.times) == 30 * 200
    np.testing.assert_array_equal(held.states[: len(trajectory.states)], trajectory.states)


@pytest.mark.parametrize(("max_speed", "outcome"), [(0.07, "timeout"), (0.04, "stalled")])
def test_a_steady_creep_faster_than_the_threshold_is_not_stalled(max_speed, outcome):
    dynamics = DoubleIntegrator2D(max_speed=max_speed)  # LQR saturates at the speed limit all the way
    trajectory = run(dynamics, NoFilter(dynamics), OPEN, [0.0, 0.0, 0.0, 0.0], [10.0, 0.0], 8.0)
    assert trajectory.outcome == outcome
    assert np.all(np.abs(np.diff(trajectory.states[-50:, 0])) > 0)  # it is moving the whole time


class Oscillator:
    """A filter plug-in that ignores u_ref and swings the robot about x = 0 (period 2 s,
    amplitude 0.05 m): per-tick speed up to 0.157 m/s, net progress none."""

    name = "oscillator"

    def observe(self, observation):
        pass

    def __call__(self, state, u_ref):
        return np.array([-(math.pi**2) * state[0], 0.0]), FilterStep(math.nan, True, True)


def test_chattering_in_place_is_stalled_although_each_tick_is_fast():
    dynamics = DoubleIntegrator2D()
    trajectory = run(dynamics, Oscillator(), OPEN, [0.05, 0.0, 0.0, 0.0], [10.0, 0.0], 10.0)
    speeds = np.linalg.norm(np.diff(trajectory.states[:, :2], axis=0), axis=1) * 200
    assert speeds.max() > 0.15
    assert trajectory.outcome == "stalled" and len(trajectory.times) == 3 * 200


def test_a_robot_slow_for_less_than_the_duration_is_not_stalled():
    dynamics = DoubleIntegrator2D()
    rule = StallRule(speed=0.05, duration=12.0)  # the ECBF holds it for less than 12 s within the limit
    trajectory = run(dynamics, ExponentialCBF(dynamics), WALL, [0.0, 0.0, 1.5, 0.0], [8.0, 0.0], 14.0, stall=rule)
    assert trajectory.outcome == "timeout"


@pytest.mark.parametrize(("speed", "duration"), [(0.0, 3.0), (0.05, -1.0), (math.nan, 3.0), (0.05, math.inf)])
def test_bad_stall_rules_are_refused(speed, duration):
    with pytest.raises(ValueError, match="stall rule needs speed > 0 m/s and duration > 0 s"):
        StallRule(speed, duration)


@pytest.mark.parametrize(
    ("stall", "message"),
    [
        ({"speed": 0.0}, "stall.speed: Input should be greater than 0"),
        ({"duration": "nan"}, "stall.duration: Input should be a finite number"),
        ({"speeed": 0.1}, r"stall.speeed: unknown field; accepted: \['duration', 'speed'\]"),
    ],
)
def test_bad_stall_specs_name_the_field(stall, message):
    from schemas.evaluation import EvaluationSpecError, parse_evaluation_spec

    with pytest.raises(EvaluationSpecError, match=message):
        parse_evaluation_spec({"sets": [{"name": "s", "count": 1}], "time_limit": 40.0, "stall": stall})


def test_the_evaluation_applies_the_spec_stall_rule():
    from orncbf.evaluation import Evaluation
    from schemas.evaluation import parse_evaluation_spec

    world = {"kind": "forest", "obstacles": 1, "radius": 0.5, "length": 4.0, "margin": 1.9, "width": 0.01}
    spec = {"sets": [{"name": "s", "count": 1, "world": world}], "time_limit": 12.0, "filters": ["ecbf"],
            "sensor": {"cells": 16, "resolution": 0.375}}  # fmt: skip
    stalled = Evaluation(parse_evaluation_spec(spec), {}).run("s", 0, "ecbf")["record"]
    assert stalled["outcome"] == "stalled" and stalled["time_s"] < 12.0
    held = Evaluation(parse_evaluation_spec({**spec, "stall": None}), {}).run("s", 0, "ecbf")["record"]
    assert held["outcome"] == "timeout" and held["time_s"] == pytest.approx(12.0)
