"""The MPC horizon sweep through `orncbf evaluate` on a local Ray cluster, and its refusals
(exit code 2, one line, before Ray starts)."""

import json

import pytest
from PIL import Image

pytest.importorskip("casadi")

from orncbf_cli.main import main
from tests.orncbf.evaluation_checkpoints import small_checkpoint

SPEC = {
    "name": "tiny_sweep",
    "dynamics": {"name": "dubins_car"},
    "goal_tolerance": 0.5,
    "time_limit": 3.0,
    "sets": [{"name": "hall", "count": 2, "seed": 0, "world": {"kind": "warehouse", "length": 8.0, "width": 8.0,
                                                                "racks": [1, 1], "boxes": [1, 1],
                                                                "rack_length": [1.0, 1.5]}}],
    "sensor": {"rate_hz": 20.0},
    "control": {"alpha": 2.6},
    "mpc": {"horizons": [3, 6]},
    "filters": ["sdf_mpc", "dcbf_mpc", "orn+sdf_mpc"],
    "trajectory_plots": 1,
}  # fmt: skip


@pytest.fixture(scope="module")
def orn_checkpoint(tmp_path_factory):
    return small_checkpoint(tmp_path_factory.mktemp("orn"), "dubins_car", "orn", cells=16, resolution=0.25)


def write_spec(path, **overrides):
    path.write_text(json.dumps({**SPEC, **overrides}))
    return path


def test_the_horizon_sweep_runs_every_method_at_every_horizon_on_the_same_scenarios(tmp_path, orn_checkpoint):
    out = tmp_path / "out"
    argv = ["evaluate", str(write_spec(tmp_path / "spec.json")), "--checkpoint", str(orn_checkpoint)]
    assert main([*argv, "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    results = json.loads((out / "results.json").read_text())
    labels = [f"{m}@N{n}" for m in ("sdf_mpc", "dcbf_mpc", "orn+sdf_mpc") for n in (3, 6)]
    assert results["filters"] == labels
    runs = results["runs"]
    assert sorted((r["filter"], r["index"]) for r in runs) == sorted((label, i) for label in labels for i in (0, 1))
    for run in runs:
        planner = run["record"]["mpc"]
        assert planner["planner"] == run["filter"].split("@")[0].split("+")[-1]
        assert planner["horizon"] == int(run["filter"].rsplit("@N", 1)[1])
        assert planner["solves"] == -(-run["record"]["steps"] // 10)  # 20 Hz replans in a 200 Hz loop
        assert 0 <= planner["fallbacks"] <= planner["solves"] and planner["solve_ms_mean"] > 0
    orn = [r for r in runs if r["filter"].startswith("orn+")]
    assert all(r["record"]["h_min"] is not None for r in orn)  # the learned filter ran over the planner
    assert all(r["record"]["h_min"] is None for r in runs if not r["filter"].startswith("orn+"))
    sweep = (out / "horizon_sweep.md").read_text()
    # rows, then the pairs twice: collision-free runs, then successes
    assert sweep.count("\n| hall | 3 |") == 3 + 3 + 3 and sweep.count("\n| hall | 6 |") == 3 + 3 + 3
    assert sweep.index("collision [95% CI]") < sweep.index("Paired collision-free") < sweep.index("Paired successes")
    with Image.open(out / "figures" / "success_vs_horizon.png") as figure:
        assert figure.size[0] > 300


@pytest.mark.parametrize(
    ("overrides", "filters", "message"),
    [
        ({}, "sdf_mcp", "'sdf_mcp' is not a filter"),
        ({"dynamics": {"name": "double_integrator_2d"}}, "sdf_mpc", "'sdf_mpc' plans for dubins_car"),
        ({}, "on+sdf_mpc", "'on+sdf_mpc' needs a checkpoint of variant 'on'"),
        ({"mpc": {"horizons": [0, 5]}}, "sdf_mpc", "mpc.horizons: horizons [0, 5]: each must be a distinct number"),
    ],
)
def test_bad_mpc_methods_are_refused_before_ray_starts(tmp_path, orn_checkpoint, capsys, overrides, filters, message):
    spec = write_spec(tmp_path / "spec.json", **overrides)
    argv = ["evaluate", str(spec), "--filters", filters, "--out", str(tmp_path / "out"), "--no-progress"]
    if "dynamics" not in overrides:
        argv += ["--checkpoint", str(orn_checkpoint)]
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
