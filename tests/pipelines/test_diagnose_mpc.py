"""`orncbf diagnose` over an MPC planner: a real `orncbf evaluate` of ORN-CBF over SDF-MPC (an
untrained checkpoint: its h is ≥ 0 nearly everywhere, so the planner drives it into the racks)
replayed through the real command line, and its refusals (exit code 2, one line)."""

import json

import pytest

pytest.importorskip("casadi")

from orncbf.evaluation.diagnosis import CAUSES
from orncbf_cli.main import main
from tests.orncbf.evaluation_checkpoints import small_checkpoint

SPEC = {
    "name": "mpc_walls", "dynamics": {"name": "dubins_car"}, "goal_tolerance": 0.5, "time_limit": 6.0,
    "sets": [{"name": "hall", "count": 1, "seed": 0, "world": {"kind": "warehouse"}}],
    "sensor": {"rate_hz": 5.0}, "control": {"rate_hz": 50.0, "alpha": 2.6},
    "oracle": {"nodes": [8], "accuracy": "medium", "tolerance": 2e-3},
    # a CPU budget no replan reaches, so that the replay cannot meet a timeout the run did not
    "mpc": {"horizons": [4], "rate_hz": 10.0, "max_solve_s": 10.0},
    "filters": ["orn+sdf_mpc"], "margin": 0.05, "trajectory_plots": 0,
}  # fmt: skip
LABEL = "orn+sdf_mpc@N4"


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """(checkpoint, results directory) of one evaluation whose only run collides."""
    root = tmp_path_factory.mktemp("mpc_diagnosis")
    checkpoint = small_checkpoint(root / "orn", "dubins_car", "orn", cells=24, resolution=0.25)
    (root / "spec.json").write_text(json.dumps(SPEC))
    results = root / "results"
    argv = ["evaluate", str(root / "spec.json"), "--checkpoint", str(checkpoint), "--in-process", "--no-progress"]
    assert main([*argv, "--out", str(results)]) == 0
    return checkpoint, results


def test_a_collision_over_the_planner_is_replayed_as_recorded_and_read(evaluated, tmp_path, capsys):
    checkpoint, results = evaluated
    (run,) = json.loads((results / "results.json").read_text())["runs"]
    assert run["filter"] == LABEL and run["record"]["outcome"] == "collision", "the planner must drive into a rack"
    out = tmp_path / "diagnosis"
    argv = ["diagnose", str(results), "--checkpoint", str(checkpoint), "--filter", "orn+sdf_mpc", "--out", str(out)]
    assert main(argv) == 0
    assert "1 collisions replayed as recorded" in capsys.readouterr().out
    body = json.loads((out / "diagnosis.json").read_text())
    (collision,) = body["collisions"]
    assert collision["filter"] == LABEL and collision["index"] == run["index"]
    assert collision["collision_time"] == pytest.approx(run["record"]["time_s"], abs=1e-9)  # the recorded tick
    assert collision["cause"] in CAUSES and body["counts"][collision["cause"]] == 1
    assert body["counts_by_filter"] == {LABEL: body["counts"]} and body["margin"] == 0.05
    readings = collision["readings"]
    assert readings and all(r["planner_fallbacks"] >= 0 for r in readings)
    assert collision["planner_fallbacks"] == sum(r["planner_fallbacks"] for r in readings)
    assert collision["planner_fallbacks"] <= run["record"]["mpc"]["fallbacks"]  # since the obstacle showed
    assert collision["infeasible_ticks"] == sum(r["infeasible_ticks"] for r in readings)
    assert collision["inside_margin_observations"] <= collision["began_below_zero_observations"]
    if collision["decisive_time"] is not None:
        decided = next(r for r in readings if r["time"] == collision["decisive_time"])
        lost = ("visible_too_late", "false_safe", "became_unsafe")  # the causes read where V < 0
        assert (decided["oracle_value"] < 0) == (collision["cause"] in lost)
    table = (out / "diagnosis.md").read_text()
    assert "| cause | collisions |" in table and f"| hall/{run['index']} | {LABEL} | {collision['cause']} |" in table
    assert "planner fallbacks" in table


def test_a_run_that_does_not_replay_as_recorded_is_refused_in_one_line(evaluated, tmp_path, capsys):
    checkpoint, results = evaluated
    document = json.loads((results / "results.json").read_text())
    record = document["runs"][0]["record"]
    record["steps"] += 7  # as if another checkpoint, margin or code had run it
    record["time_s"] = record["steps"] / 50.0
    tampered = tmp_path / "tampered"
    tampered.mkdir()
    (tampered / "results.json").write_text(json.dumps(document))
    out = tmp_path / "diagnosis"
    argv = ["diagnose", str(tampered), "--checkpoint", str(checkpoint), "--filter", LABEL, "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"hall/0 with {LABEL} replayed as collision at" in err and "(3 replays)" in err
    assert "(steps, time_s differ): not the same run" in err
    assert err.count("\n") == 1 and "Traceback" not in err and not out.exists()


@pytest.mark.parametrize("name", ["orn+sdf_mpc@N9", "on+sdf_mpc", "orn"])
def test_a_filter_the_results_do_not_hold_is_refused_in_one_line(evaluated, tmp_path, capsys, name):
    checkpoint, results = evaluated
    out = tmp_path / "diagnosis"
    assert main(["diagnose", str(results), "--checkpoint", str(checkpoint), "--filter", name, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--filter {name!r}" in err and f"holds no runs of it (its filters: {LABEL})" in err
    assert err.count("\n") == 1 and not out.exists()
