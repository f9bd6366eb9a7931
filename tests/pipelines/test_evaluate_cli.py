"""`orncbf evaluate` end to end on a local Ray cluster (and in-process), its refusals, and the
learned filter giving the same trajectory through the model server as in-process."""

import json

import numpy as np
import pytest
from PIL import Image

from orncbf.checkpoints.load import load_checkpoint
from orncbf.dynamics import DubinsCar
from orncbf.evaluation import Evaluation, LearnedSource, build_scenario
from orncbf.evaluation.learned import LearnedCBF, ModelPayloads
from orncbf.evaluation.remote import ServerPayloads
from orncbf.sim import Sensor, nominal_controller, simulate
from orncbf_cli.main import main
from schemas.evaluation import parse_evaluation_spec
from tests.orncbf.evaluation_checkpoints import small_checkpoint

SPEC = {
    "name": "tiny",
    "dynamics": {"name": "dubins_car"},
    "goal_tolerance": 0.5,
    "time_limit": 4.0,
    "sets": [
        {"name": "hall", "count": 2, "seed": 0, "world": {"kind": "warehouse", "length": 8.0, "width": 8.0,
                                                           "racks": [1, 1], "boxes": [1, 1],
                                                           "rack_length": [1.0, 1.5]}},
        {"name": "forest", "count": 2, "seed": 0, "world": {"kind": "forest", "obstacles": 3, "length": 6.0}},
    ],
    "sensor": {"rate_hz": 10.0},
    "control": {"alpha": 2.6},
    "oracle": {"nodes": [8], "scenarios": 1},
    "filters": ["orn", "sdf_cbf", "none"],
    "trajectory_plots": 1,
}  # fmt: skip


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("checkpoints")
    return {variant: small_checkpoint(root / variant, "dubins_car", variant, cells=16, resolution=0.25)
            for variant in ("orn", "on")}  # fmt: skip


def write_spec(path, **overrides):
    path.write_text(json.dumps({**SPEC, **overrides}))
    return path


def test_evaluate_on_a_local_ray_cluster_writes_results_table_and_figures(tmp_path, checkpoints, capsys):
    spec = write_spec(tmp_path / "spec.json")
    out = tmp_path / "out"
    argv = ["evaluate", str(spec), "--checkpoint", str(checkpoints["orn"]), "--checkpoint", str(checkpoints["on"])]
    argv += ["--filters", "orn,on,sdf_cbf,oracle,none", "--out", str(out), "--workers", "2", "--no-progress"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "hall: success orn" in printed and "hall: collision orn" in printed
    results = json.loads((out / "results.json").read_text())
    runs = results["runs"]
    assert len(runs) == 2 * 2 * 4 + 2 * 1  # the oracle runs the first scenario of each set only
    assert {r["filter"] for r in runs} == {"orn", "on", "sdf_cbf", "oracle", "none"}
    for run in runs:
        assert run["record"]["outcome"] in ("reached", "collision", "stalled", "timeout")
        assert run["record"]["steps"] > 0 and run["record"]["observations"] >= 1
    summary = results["summary"]["hall"]["orn"]
    assert summary["runs"] == 2
    assert sum(summary[rate]["count"] for rate in ("success", "collision", "stalled", "timeout")) == 2
    assert results["summary"]["forest"]["oracle"]["runs"] == 1
    assert {s["filter"] for s in results["series"]} == {"orn", "on", "sdf_cbf", "oracle", "none"}
    assert results["machine"]["workers"] == 2
    table = (out / "results.md").read_text()
    assert "success [95% CI]" in table
    summary_table = table.split("success [95% CI]", 1)[1].split("\n\n", 1)[0]  # the paired tables follow it
    assert summary_table.count("\n| hall |") == 5
    figures = {p.name for p in (out / "figures").iterdir()}
    assert figures == {
        "success_rates.png", "outcomes.png", "trajectories_hall_0.png", "h_hall_0.png", "trajectories_forest_0.png",
        "h_forest_0.png",
    }  # fmt: skip
    for name in figures:
        with Image.open(out / "figures" / name) as image:
            assert image.size[0] > 300

    # Ray and a single process run the same numbers
    again = tmp_path / "again"
    argv = ["evaluate", str(spec), "--checkpoint", str(checkpoints["orn"]), "--filters", "orn,none", "--count", "1"]
    assert main([*argv, "--out", str(again), "--in-process", "--no-progress"]) == 0
    in_process = json.loads((again / "results.json").read_text())["runs"]
    on_ray = {(r["set"], r["index"], r["filter"]): r["record"] for r in runs}
    for run in in_process:
        expected = on_ray[(run["set"], run["index"], run["filter"])]
        for key in ("outcome", "steps", "min_clearance_m", "path_length_m", "h_min"):
            assert run["record"][key] == expected[key]


@pytest.mark.parametrize(
    ("filters", "message"),
    [
        ("orn,mpc", "'mpc' is not a filter (accepted: orn, on, ecbf, sdf_cbf, oracle, none, sdf_mpc, dcbf_mpc, "),
        ("ecbf", "'ecbf' is the double integrator's ECBF; dubins_car uses 'sdf_cbf'"),
        ("on", "'on' needs a checkpoint of variant 'on' (--checkpoint PATH)"),
        ("none,none", "name a filter twice"),
    ],
)
def test_bad_filters_are_refused_before_anything_runs(tmp_path, checkpoints, capsys, filters, message):
    spec = write_spec(tmp_path / "spec.json")
    argv = ["evaluate", str(spec), "--checkpoint", str(checkpoints["orn"]), "--filters", filters]
    assert main([*argv, "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_checkpoint_for_another_robot_is_refused(tmp_path, capsys):
    other = small_checkpoint(tmp_path / "di", "double_integrator_2d", "orn", cells=16, resolution=0.25)
    spec = write_spec(tmp_path / "spec.json")
    assert main(["evaluate", str(spec), "--checkpoint", str(other), "--out", str(tmp_path / "out"), "--in-process",
                 "--filters", "orn"]) == 2  # fmt: skip
    assert "trained for double_integrator_2d" in capsys.readouterr().err


def test_learned_filter_through_the_model_server_matches_in_process(checkpoints):
    from tests.services.servers import ServerProcess

    dynamics = DubinsCar()
    spec = parse_evaluation_spec({**SPEC, "time_limit": 2.0})
    scenario = build_scenario(spec, spec.sets[0], 0, dynamics)
    sensor = Sensor((16, 16), 0.25)
    model = load_checkpoint(checkpoints["orn"]).model
    local = simulate(scenario, dynamics, nominal_controller(dynamics), LearnedCBF("orn", dynamics, ModelPayloads(model),
                     2.6), sensor, sensor_rate=10.0)  # fmt: skip
    server = ServerProcess(checkpoints["orn"]).wait_ready()
    try:
        remote_payloads = ServerPayloads(server.url)
        remote = simulate(scenario, dynamics, nominal_controller(dynamics), LearnedCBF("orn", dynamics,
                          remote_payloads, 2.6), sensor, sensor_rate=10.0)  # fmt: skip
        remote_payloads.close()
        evaluation = Evaluation(
            spec, {"orn": LearnedSource(server.url, server=True)}, ["orn"]
        )  # manifest via /v1/model
        assert evaluation.plugins["orn"].sensor.cells == (16, 16)
    finally:
        server.stop()
    assert remote.outcome == local.outcome and len(remote.times) == len(local.times)
    np.testing.assert_array_equal(remote.states, local.states)
    np.testing.assert_array_equal(remote.h, local.h)


def test_a_filter_without_an_observation_size_is_refused_before_ray_starts(tmp_path, capsys):
    spec = write_spec(tmp_path / "spec.json")
    assert main(["evaluate", str(spec), "--filters", "sdf_cbf", "--out", str(tmp_path / "out"), "--no-progress"]) == 2
    assert "'sdf_cbf' needs the observation size: set sensor.cells and sensor.resolution" in capsys.readouterr().err
