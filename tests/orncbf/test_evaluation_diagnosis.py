"""Collision diagnosis: a Dubins car driven into a wall, read against the real HJ oracle.

The car heads straight at a wall; no filter steers. What decides the cause is the h that
the filter *reports*, so two stand-in filters (named as such) drive without steering and
report h = +1 (a model that calls everything safe) or h = −1 (one that calls everything
unsafe). Against the oracle of the same observations they must read as `false_safe` and
`began_below_zero`; h = −0.05 from a filter that subtracted a margin δ = 0.1 (its model says
+0.05) as `inside_margin`; a wall that first shows closer than the turning radius reads as
`visible_too_late`.
"""

import math

import numpy as np
import pytest

from orncbf.dynamics import DubinsCar
from orncbf.evaluation.diagnosis import (
    CAUSES,
    ObservationReading,
    cause_counts,
    classify,
    diagnose,
    obstacle_hit,
    sensor_only_cells,
    shows,
)
from orncbf.evaluation.oracle import OracleCBF
from orncbf.sim import FilterStep, Observation, Scenario, Sensor, World, simulate
from orncbf.solver_settings import SolverSettings

CELLS, RESOLUTION = (24, 24), 0.25  # a 6 m window, as the paper's


class ReportsConstantH:
    """Stand-in filter: passes u_ref through and reports a fixed h (no model behind it)."""

    name = "constant"

    def __init__(self, h: float) -> None:
        self.h = h

    def observe(self, observation: Observation) -> None:
        pass

    def __call__(self, state: np.ndarray, u_ref: np.ndarray) -> tuple[np.ndarray, FilterStep]:
        return np.asarray(u_ref, dtype=float), FilterStep(self.h, True, False)


def straight(state: np.ndarray, goal: np.ndarray) -> np.ndarray:
    return np.zeros(1)  # ω = 0: straight ahead, into the wall


@pytest.fixture(scope="module")
def oracle() -> OracleCBF:
    settings = SolverSettings(accuracy="medium", tolerance=2e-3, window=0.5, max_time=12.0)
    return OracleCBF(DubinsCar(), CELLS, RESOLUTION, (12,), settings, alpha=2.6)


def wall_run(distance: float, h: float):
    world = World(rectangles=np.array([[distance, -5.0, distance + 0.5, 5.0]]))
    scenario = Scenario(world, np.array([0.0, 0.0, 0.0]), np.array([20.0, 0.0]), time_limit=20.0, goal_tolerance=0.3)
    trajectory = simulate(
        scenario,
        DubinsCar(),
        straight,
        ReportsConstantH(h),
        Sensor(CELLS, RESOLUTION),
        filter_rate=50.0,
        sensor_rate=5.0,
        keep_observations=True,
    )
    return world, trajectory


@pytest.mark.parametrize(
    ("h", "margin", "cause"),
    [(1.0, 0.0, "false_safe"), (-1.0, 0.0, "began_below_zero"), (-1.0, 0.1, "began_below_zero"),
     (-0.05, 0.1, "inside_margin")],
)  # fmt: skip
def test_a_model_that_lies_about_h_is_named(oracle, h, margin, cause):
    world, trajectory = wall_run(6.0, h)
    assert trajectory.outcome == "collision"
    result = diagnose(
        trajectory, world, oracle, set_name="s", index=0, filter_name="constant", dt=1 / 50, margin=margin
    )
    assert result.cause == cause
    in_band = sum(r.oracle_value >= 0 for r in result.readings) if h < 0 <= h + margin else 0
    assert result.inside_margin_observations == in_band and (in_band > 0) == (cause == "inside_margin")
    assert result.planner_fallbacks is None and all(r.planner_fallbacks is None for r in result.readings)
    first = result.readings[0]
    assert first.obstacle_visible and first.oracle_value > 0  # the wall shows ~3 m ahead, beyond R = 2 m
    assert result.obstacle_visible_since == pytest.approx(3.0 - 0.25, abs=0.45)  # 6 m away, seen at ≤ 3 m
    values = [r.oracle_value for r in result.readings]
    assert values[-1] < 0  # by the end no control could have turned away
    if cause == "false_safe":
        assert result.decisive_time is not None and values[0] > 0
        decided = next(r for r in result.readings if r.time == result.decisive_time)
        assert decided.oracle_value < 0 and decided.h >= 0
    assert result.collision_time == pytest.approx(6.0, abs=0.05)


def test_a_wall_first_seen_inside_the_turning_radius_is_too_late(oracle):
    world, trajectory = wall_run(1.0, 1.0)  # in the first observation, 1 m ahead, R = 2 m
    result = diagnose(trajectory, world, oracle, set_name="s", index=0, filter_name="constant", dt=1 / 50)
    assert result.cause == "visible_too_late"
    assert result.obstacle_visible_since == 0.0 and result.readings[0].oracle_value < 0


def test_a_run_that_did_not_collide_is_refused(oracle):
    world = World()
    scenario = Scenario(world, np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0]), time_limit=5.0, goal_tolerance=0.3)
    trajectory = simulate(
        scenario,
        DubinsCar(),
        straight,
        ReportsConstantH(1.0),
        Sensor(CELLS, RESOLUTION),
        filter_rate=50.0,
        keep_observations=True,
    )
    with pytest.raises(ValueError, match="ended reached, not in a collision"):
        diagnose(trajectory, world, oracle, set_name="s", index=0, filter_name="constant", dt=1 / 50)


def reading(time: float, h: float, value: float) -> ObservationReading:
    return ObservationReading(time, h, value, 0, True)


def test_the_first_telling_observation_decides():
    assert classify([reading(0, 1, -0.1)]) == ("visible_too_late", 0)
    assert classify([reading(0, 1, 0.5), reading(1, 0.2, -0.1), reading(2, -1, 0.3)]) == ("false_safe", 1)
    assert classify([reading(0, 1, 0.5), reading(1, -0.2, 0.1), reading(2, 1, -0.3)]) == ("began_below_zero", 1)
    assert classify([reading(0, 1, 0.5), reading(1, -0.2, -0.1)]) == ("became_unsafe", 1)  # both agree: lost
    assert classify([reading(0, 1, 0.5), reading(1, 0.2, 0.1)]) == ("undetected", None)
    # a filter's h − δ below zero where its model's h and the oracle's V are not: the margin band
    assert classify([reading(0, 1, 0.5), reading(1, -0.05, 0.1)], margin=0.12) == ("inside_margin", 1)
    assert classify([reading(0, 1, 0.5), reading(1, -0.2, 0.1)], margin=0.12) == ("began_below_zero", 1)
    assert classify([reading(0, 1, 0.5), reading(1, -0.05, 0.1)]) == ("began_below_zero", 1)  # δ = 0: no band
    assert classify([reading(0, 1, 0.5), reading(1, -0.05, -0.1)], margin=0.12) == ("became_unsafe", 1)
    assert classify([]) == ("undetected", None)
    assert list(cause_counts([])) == list(CAUSES) and sum(cause_counts([]).values()) == 0


def test_the_obstacle_hit_and_its_cells():
    world = World(discs=np.array([[2.0, 0.0, 0.5], [-3.0, 1.0, 0.3]]), rectangles=np.array([[0.0, 3.0, 1.0, 4.0]]))
    hit = obstacle_hit(world, np.array([1.5, 0.0]))
    np.testing.assert_array_equal(hit.discs, [[2.0, 0.0, 0.5]])
    assert len(hit.rectangles) == 0
    assert len(obstacle_hit(world, np.array([0.5, 2.99])).rectangles) == 1
    sensor = Sensor((24, 24), 0.25)
    observation = sensor.observe(world, np.array([0.0, 0.0]), 0.0, 0.0)
    assert shows(observation, hit, 0.0)
    far = World(discs=np.array([[20.0, 0.0, 0.5]]))
    assert not shows(observation, far, 0.0)
    # The sensor marks a cell occupied when its closed square touches the disc; some of those
    # cells have their centre outside the disc, which the cell-centre rule leaves free.
    ring = sensor_only_cells(observation, world, np.array([2.0, 0.0]), radius=1.0)
    assert ring > 0
    assert sensor_only_cells(observation, world, np.array([0.0, -2.5]), radius=0.2) == 0
    assert math.isfinite(ring)


def test_the_command_reads_the_collisions_of_an_evaluation(tmp_path, capsys):
    import json

    from orncbf_cli.main import main
    from tests.orncbf.evaluation_checkpoints import small_checkpoint

    checkpoint = small_checkpoint(tmp_path / "orn", "dubins_car", "orn", cells=24, resolution=0.25)
    spec = {
        "name": "walls", "dynamics": {"name": "dubins_car"}, "goal_tolerance": 0.5, "time_limit": 14.0,
        "sets": [{"name": "hall", "count": 2, "seed": 0, "world": {"kind": "warehouse"}}],
        "sensor": {"rate_hz": 5.0}, "control": {"rate_hz": 50.0, "alpha": 2.6},
        "oracle": {"nodes": [8], "accuracy": "medium", "tolerance": 2e-3},
        "filters": ["none"], "trajectory_plots": 1,
    }  # fmt: skip
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    results = tmp_path / "results"
    argv = ["evaluate", str(tmp_path / "spec.json"), "--checkpoint", str(checkpoint), "--filters", "none"]
    assert main([*argv, "--in-process", "--no-progress", "--out", str(results)]) == 0
    collided = [r for r in json.loads((results / "results.json").read_text())["runs"]
                if r["record"]["outcome"] == "collision"]  # fmt: skip
    assert collided, "no filter in a walled hall must collide"
    out = tmp_path / "diagnosis"
    argv = ["diagnose", str(results), "--checkpoint", str(checkpoint), "--filter", "none", "--limit", "1"]
    assert main([*argv, "--out", str(out)]) == 0
    body = json.loads((out / "diagnosis.json").read_text())
    assert sum(body["counts"].values()) == 1 and len(body["collisions"]) == 1
    assert body["collisions"][0]["index"] == collided[0]["index"] and body["collisions"][0]["readings"]
    assert "| cause | collisions |" in (out / "diagnosis.md").read_text()
    assert main(["diagnose", str(tmp_path), "--checkpoint", str(checkpoint), "--out", str(out)]) == 2
    assert "holds no results.json" in capsys.readouterr().err
