"""`orncbf tune-ecbf` on a 2×1 gain grid and `orncbf density-sweep` on two
tiny densities (in-process): their files, their ranking, their agreement with direct runs, their refusals."""

import json

import pytest
from PIL import Image

from orncbf.evaluation import Evaluation
from orncbf.evaluation.tuning import rank_gains, with_ecbf_gains
from orncbf_cli.main import main
from schemas.evaluation import parse_evaluation_spec

SPEC = {
    "name": "tiny_forest",
    "dynamics": {"name": "double_integrator_2d"},
    "time_limit": 8.0,
    "sets": [
        {"name": "near", "count": 3, "seed": 1,
         "world": {"kind": "forest", "obstacles": 3, "radius": 0.5, "length": 6.0, "margin": 2.0, "width": 1.0}},
    ],
    "sensor": {"rate_hz": 5.0},
    "stall": {"speed": 0.05, "duration": 2.0},
    "filters": ["ecbf", "none"],
}  # fmt: skip
OBSERVATION = ["--cells", "16", "--resolution", "0.375"]


def write_spec(path, **overrides):
    path.write_text(json.dumps({**SPEC, **overrides}))
    return path


def test_tune_ecbf_ranks_a_grid_by_collisions_then_success_and_matches_direct_runs(tmp_path, capsys):
    spec = write_spec(tmp_path / "spec.json")
    out = tmp_path / "tuned"
    argv = ["tune-ecbf", str(spec), "--set", "near", "--k0", "0.2,2", "--k1", "3", "--count", "2", *OBSERVATION]
    assert main([*argv, "--in-process", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "| rank | K = [k0, k1] |" in printed and "best K = [" in printed
    document = json.loads((out / "results.json").read_text())
    assert document["grid"] == {"k0": [0.2, 2.0], "k1": [3.0]}
    assert document["set"]["count"] == 2 and document["sensor"] == {"cells": 16, "resolution": 0.375}
    ranking = document["ranking"]
    assert [(r["k0"], r["k1"]) for r in ranking] in ([(0.2, 3.0), (2.0, 3.0)], [(2.0, 3.0), (0.2, 3.0)])
    assert ranking == rank_gains(ranking)  # the file is in ranked order
    assert document["best"] == {"k0": ranking[0]["k0"], "k1": ranking[0]["k1"]}
    letters = {"reached": "R", "collision": "C", "stalled": "S", "timeout": "T"}
    base = parse_evaluation_spec({**SPEC, "sensor": {"rate_hz": 5.0, "cells": 16, "resolution": 0.375}})
    for row in ranking:  # every outcome is the one a direct run of that K gives
        direct = Evaluation(with_ecbf_gains(base, (row["k0"], row["k1"]), "near", 2), {})
        outcomes = "".join(letters[direct.run("near", k, "ecbf")["record"]["outcome"]] for k in range(2))
        assert row["outcomes"] == outcomes and row["runs"] == 2
        assert row["collision"]["count"] == outcomes.count("C") and row["success"]["count"] == outcomes.count("R")
    assert "Best: K = [" in (out / "results.md").read_text()


def test_rank_gains_puts_fewer_collisions_before_more_successes():
    def row(k0, collisions, successes, stalls=0):
        return {"k0": k0, "k1": 1.0, "runs": 10, "collision": {"count": collisions}, "success": {"count": successes},
                "stalled": {"count": stalls}}  # fmt: skip

    ranked = rank_gains([row(1.0, 2, 8), row(2.0, 1, 1), row(3.0, 1, 5, 2), row(4.0, 1, 5, 1), row(0.5, 1, 5, 1)])
    assert [r["k0"] for r in ranked] == [0.5, 4.0, 3.0, 2.0, 1.0]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--k0", "a,1", "--k1", "1"], "--k0 'a,1': give comma-separated numbers"),
        (["--k0", "0,1", "--k1", "1"], "k0 = [0.0, 1.0]: give distinct gains, each > 0"),
        (["--k0", "1", "--k1", "1", "--set", "far", *OBSERVATION], "set 'far' is not in the spec (sets: near)"),
        (["--k0", "1", "--k1", "1", "--cells", "16"], "'ecbf' needs the observation size"),
    ],
)
def test_tune_ecbf_refuses_bad_arguments_in_one_line(tmp_path, capsys, extra, message):
    spec = write_spec(tmp_path / "spec.json")
    argv = ["tune-ecbf", str(spec), "--set", "near", *extra, "--out", str(tmp_path / "out"), "--in-process"]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert message in error and len(error.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_tune_ecbf_refuses_a_dubins_spec(tmp_path, capsys):
    spec = write_spec(tmp_path / "spec.json", dynamics={"name": "dubins_car"}, filters=["none"])
    argv = ["tune-ecbf", str(spec), "--set", "near", "--k0", "1", "--k1", "1", "--out", str(tmp_path / "o")]
    assert main([*argv, *OBSERVATION, "--in-process"]) == 2
    assert "the ECBF is the double integrator's" in capsys.readouterr().err


def test_density_sweep_writes_rates_per_obstacle_count_and_the_figure(tmp_path, capsys):
    spec = write_spec(tmp_path / "spec.json")
    out = tmp_path / "density"
    argv = ["density-sweep", str(spec), "--set", "near", "--obstacles", "1,3", "--filters", "ecbf,none", "--count", "2"]
    assert main([*argv, *OBSERVATION, "--in-process", "--out", str(out), "--no-progress"]) == 0
    assert " 3 trunks  none" in capsys.readouterr().out
    document = json.loads((out / "density.json").read_text())
    assert document["obstacles"] == [1, 3] and document["scenarios"] == 2
    assert document["placed_trunks_mean"][0] == 1.0 and 2.0 <= document["placed_trunks_mean"][1] <= 3.0
    results = json.loads((out / "results.json").read_text())
    assert {s["name"]: s["world"]["obstacles"] for s in results["spec"]["sets"]} == {"near_n1": 1, "near_n3": 3}
    assert len(results["runs"]) == 2 * 2 * 2
    for row in document["rows"]:  # the compact rows are the summaries of the runs
        set_name = f"near_n{row['obstacles']}"
        runs = [r["record"]["outcome"] for r in results["runs"] if (r["set"], r["filter"]) == (set_name, row["filter"])]
        assert row["collision"]["count"] == runs.count("collision") and row["success"]["count"] == runs.count("reached")
    assert [r["filter"] for r in document["rows"]] == ["ecbf", "none", "ecbf", "none"]
    with Image.open(out / "figures" / "density.png") as image:
        assert image.size[0] > 500
    assert not any(p.name.startswith("trajectories_") for p in (out / "figures").iterdir())


def test_density_sweep_refuses_a_warehouse_set_and_bad_counts(tmp_path, capsys):
    spec = write_spec(tmp_path / "spec.json")
    argv = ["density-sweep", str(spec), "--set", "near", "--filters", "none", *OBSERVATION]
    argv += ["--out", str(tmp_path / "o")]
    assert main([*argv, "--obstacles", "4,x"]) == 2
    assert "--obstacles '4,x': give comma-separated numbers" in capsys.readouterr().err
    assert main([*argv, "--obstacles", "4,4"]) == 2
    assert "obstacles [4, 4]: give distinct counts" in capsys.readouterr().err
    hall = write_spec(tmp_path / "hall.json", dynamics={"name": "dubins_car"}, filters=["none"],
                      sets=[{"name": "near", "count": 1, "world": {"kind": "warehouse"}}])  # fmt: skip
    assert main(["density-sweep", str(hall), "--set", "near", *OBSERVATION, "--out", str(tmp_path / "o")]) == 2
    assert "set 'near' is a warehouse; a density sweep varies a forest's obstacles" in capsys.readouterr().err
