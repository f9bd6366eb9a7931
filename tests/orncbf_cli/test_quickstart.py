"""`orncbf quickstart` end to end on tiny specs (the README's first command runs it on the
packaged orncbf_cli/quickstart_specs/): every step's output exists, and a second run reuses
what the first did."""

import json

import pytest
import yaml

from orncbf_cli.main import main

DYNAMICS = {"name": "dubins_car", "parameters": {"speed": 0.4, "max_turn_rate": 0.5}}

DATAGEN = {
    "name": "quickstart_test",
    "dynamics": DYNAMICS,
    "grid": {"shape": [20, 20, 18], "patch": [8, 8]},
    "costmaps": {"source": "warehouse", "count": 2, "size_m": 2.4, "resolution": 0.12},
    "augment": "dihedral",
    "solver": {"accuracy": "high", "tolerance": 1.0e-3, "window": 0.5, "max_time": 20.0},
    "shards": {"size": 1},
    "seed": 0,
}
TRAIN = {
    "name": "quickstart_test",
    "variant": "orn",
    "epochs": 2,
    "batch_size": 4,
    "val_fraction": 0.5,
    "model": {"hyper": {"channels": [4, 8], "pooled_size": 2, "latent_dim": 16}},
    "tensorboard": False,
}
EVALUATE = {
    "name": "quickstart_test",
    "dynamics": DYNAMICS,
    "goal_tolerance": 0.5,
    "time_limit": 2.0,
    "sets": [{"name": "hall", "count": 1, "seed": 0,
              "world": {"kind": "warehouse", "length": 8.0, "width": 8.0, "racks": [1, 1], "boxes": [1, 1],
                        "rack_length": [1.0, 1.5]}}],
    "sensor": {"rate_hz": 10.0},
    "control": {"alpha": 2.6},
    "filters": ["orn", "sdf_cbf", "none"],
    "trajectory_plots": 1,
}  # fmt: skip


def test_quickstart_runs_every_step_and_a_rerun_reuses_them(tmp_path, capfd):
    specs = tmp_path / "specs"
    specs.mkdir()
    for name, spec in (("datagen", DATAGEN), ("train", TRAIN), ("evaluate", EVALUATE)):
        (specs / f"{name}.yaml").write_text(yaml.safe_dump(spec))
    out = tmp_path / "run"
    argv = ["quickstart", "--specs", str(specs), "--out", str(out), "--workers", "1"]

    assert main(argv) == 0
    first = capfd.readouterr().out
    for number in range(1, 6):
        assert f"[{number}/5]" in first
    assert "runtime vs /v1/evaluate max difference 0.0e+00" in first
    assert "quickstart done in" in first
    assert json.loads((out / "store" / "zarr.json").read_text())  # a Zarr v3 store
    assert {"best", "last", "train_log.jsonl"} <= {p.name for p in (out / "train").iterdir()}
    assert (out / "plots" / "h_vs_value.png").stat().st_size > 0
    results = json.loads((out / "evaluation" / "results.json").read_text())
    assert {run["filter"] for run in results["runs"]} == {"orn", "sdf_cbf", "none"}
    log = (out / "train" / "train_log.jsonl").read_text().splitlines()

    assert main(argv) == 0
    captured = capfd.readouterr()
    second = captured.out
    assert "reusing the finished run" in second
    assert "reusing" in second.split("[5/5]", 1)[1]
    assert "(0 in this run" in captured.out + captured.err  # every shard was already complete
    assert (out / "train" / "train_log.jsonl").read_text().splitlines() == log

    # other specs over the same folder: refused with the differing field, nothing overwritten
    (specs / "train.yaml").write_text(yaml.safe_dump({**TRAIN, "batch_size": 2}))
    with pytest.raises(SystemExit, match="remove it or pass --out"):
        main(argv)
    assert "the train spec differs in ['batch_size']" in capfd.readouterr().err
    assert (out / "train" / "train_log.jsonl").read_text().splitlines() == log


def test_quickstart_refuses_a_specs_folder_without_its_three_specs(tmp_path, capsys):
    (tmp_path / "datagen.yaml").write_text("{}")
    assert main(["quickstart", "--specs", str(tmp_path), "--out", str(tmp_path / "run")]) == 2
    assert "has no train.yaml" in capsys.readouterr().err
