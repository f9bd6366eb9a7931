"""The safety margin written by `orncbf train` (into best/ and last/) and by `orncbf calibrate`
(in place, atomically, hashes valid), on tiny real stores; bad inputs exit 2 in one line."""

import contextlib
import io
import json

import numpy as np
import pytest
import torch

from orncbf.checkpoints.format import WEIGHTS
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.margin import SafetyMargin
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.write import write_checkpoint
from orncbf.store import DatasetReader
from orncbf.training.calibration import calibrate, unsafe_node_values
from orncbf.training.geometry import DatasetGeometry
from orncbf_cli.main import main
from tests.orncbf.training_stores import cached_training_store, tiny_spec

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def store():
    return cached_training_store()


@pytest.fixture(scope="module")
def trained(store, tmp_path_factory):
    """A 2-epoch run through `orncbf train`; (run directory, the JSON line it printed)."""
    root = tmp_path_factory.mktemp("calibrated")
    spec = root / "spec.json"
    spec.write_text(json.dumps(tiny_spec(epochs=2)))
    out = root / "run"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["train", str(spec), "--store", store, "--out", str(out)]) == 0
    return out, json.loads(printed.getvalue().strip().splitlines()[-1])


def test_train_calibrates_best_and_last_on_the_validation_split(trained, store):
    out, printed = trained
    reader = DatasetReader(store)
    for name in ("best", "last"):
        checkpoint = load_checkpoint(out / name)  # verifies every hash
        margin = checkpoint.manifest.margin
        assert isinstance(margin, SafetyMargin)
        assert (margin.epsilon, margin.confidence, margin.samples.split) == (0.01, 0.95, "val")
        assert margin.samples.store == store and margin.samples.spec_hash == reader.attributes["spec_hash"]
        dataset = checkpoint.manifest.dataset
        assert dataset is not None and dataset.split is not None
        validation = reader.split(dataset.split.val_fraction, dataset.split.seed)[1]
        assert margin.samples.observations == len(validation) == dataset.validation_samples
        assert margin.costmaps == 2  # round(0.34 · 6) held-out costmaps, 8 augmented copies each
        again = calibrate(checkpoint.model, reader, validation, "val", 0.01, 0.95)
        assert again == margin
        h = unsafe_node_values(checkpoint.model, reader, validation, DatasetGeometry.from_reader(reader))
        assert margin.nodes == h.size and margin.false_safe == int((h - margin.delta > 0).sum())
    best_margin = read_manifest(out / "best")[1].margin
    assert best_margin is not None and printed["margin"] == best_margin.to_dict()


def test_train_without_calibration_writes_no_margin(store, tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(tiny_spec(epochs=1, calibration=None)))
    assert main(["train", str(spec), "--store", store, "--out", str(tmp_path / "run")]) == 0
    manifest = read_manifest(tmp_path / "run" / "best")[1]
    assert manifest.margin is None and manifest.delta == 0.0
    assert "margin" not in manifest.to_dict()


def test_calibrate_rewrites_the_margin_in_place_and_keeps_the_weights(trained, store, tmp_path, capsys):
    source = load_checkpoint(trained[0] / "best")
    checkpoint = write_checkpoint(tmp_path / "best", source.model, source.manifest)
    before = read_manifest(checkpoint)
    assert main(["calibrate", str(checkpoint), "--store", store, "--epsilon", "0.05", "--confidence", "0.9"]) == 0
    printed = capsys.readouterr().out
    directory, manifest, files = read_manifest(checkpoint)  # hashes valid
    margin = manifest.margin
    assert isinstance(margin, SafetyMargin)
    assert (margin.epsilon, margin.confidence, margin.samples.split) == (0.05, 0.9, "val")
    assert f"δ = {margin.delta:.6g} m" in printed and f"k/n = {margin.false_safe}/{margin.nodes}" in printed
    assert f"upper bound {margin.upper_bound:.4g}" in printed
    assert files[WEIGHTS] == before[2][WEIGHTS]
    assert manifest.manifest_sha256 != before[1].manifest_sha256
    assert {k: v for k, v in manifest.to_dict().items() if k not in ("margin", "manifest_sha256")} == {
        k: v for k, v in before[1].to_dict().items() if k not in ("margin", "manifest_sha256")
    }
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best"]  # no staging or .previous left

    assert main(["calibrate", str(checkpoint), "--store", store, "--split", "all", "--epsilon", "0.05"]) == 0
    everything = read_manifest(checkpoint)[1].margin
    assert everything is not None
    assert everything.samples.split == "all" and everything.samples.observations == 48 and everything.costmaps == 6


def test_calibrate_raises_delta_to_min_delta_and_says_so(trained, store, tmp_path, capsys):
    source = load_checkpoint(trained[0] / "best")
    checkpoint = write_checkpoint(tmp_path / "best", source.model, source.manifest)
    assert main(["calibrate", str(checkpoint), "--store", store, "--epsilon", "0.05"]) == 0
    certified = read_manifest(checkpoint)[1].margin
    assert certified is not None and certified.certified_delta == certified.delta and certified.min_delta == 0
    floor = certified.delta + 1.0
    capsys.readouterr()
    assert main(["calibrate", str(checkpoint), "--store", store, "--epsilon", "0.05", "--min-delta", str(floor)]) == 0
    printed = capsys.readouterr().out
    margin = read_manifest(checkpoint)[1].margin
    assert margin is not None and margin.delta == pytest.approx(floor) and margin.min_delta == pytest.approx(floor)
    assert margin.certified_delta == certified.delta and margin.false_safe <= certified.false_safe
    assert f"(certified {certified.delta:.6g}, raised to min-delta)" in printed


def test_calibrate_on_a_held_out_store_needs_split_all(trained, tmp_path, capsys):
    other = cached_training_store(num_costmaps=2, augment=False, seed=7)  # same geometry, another spec
    source = load_checkpoint(trained[0] / "best")
    checkpoint = write_checkpoint(tmp_path / "best", source.model, source.manifest)
    assert main(["calibrate", str(checkpoint), "--store", other]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1
    assert "split 'val' needs the store the checkpoint was trained on" in error and "use split 'all'" in error
    assert main(["calibrate", str(checkpoint), "--store", other, "--split", "all", "--epsilon", "0.2"]) == 0
    margin = read_manifest(checkpoint)[1].margin
    assert margin is not None
    assert (margin.samples.store, margin.samples.observations, margin.costmaps) == (other, 2, 2)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--epsilon", "0"], "--epsilon must be a number strictly between 0 and 1, got 0.0"),
        (["--epsilon", "nan"], "--epsilon must be a number strictly between 0 and 1, got nan"),
        (["--confidence", "1.5"], "--confidence must be a number strictly between 0 and 1, got 1.5"),
        (["--epsilon", "1e-6"], "epsilon = 1e-06 cannot be certified at confidence 0.95 from n ="),
        (["--min-delta", "-0.1"], "--min-delta must be a finite number >= 0 (metres), got -0.1"),
        (["--min-delta", "nan"], "--min-delta must be a finite number >= 0 (metres), got nan"),
    ],
)
def test_bad_calibrate_inputs_exit_2_in_one_line(trained, store, arguments, message, capsys):
    before = read_manifest(trained[0] / "last")[1]
    assert main(["calibrate", str(trained[0] / "last"), "--store", store, *arguments]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and error.startswith("orncbf calibrate: error: ") and message in error
    assert read_manifest(trained[0] / "last")[1] == before


def test_calibrate_refuses_what_is_not_a_checkpoint_or_a_store(trained, store, tmp_path, capsys):
    assert main(["calibrate", str(tmp_path / "nothing"), "--store", store]) == 2
    assert "no checkpoint directory at" in capsys.readouterr().err
    assert main(["calibrate", str(trained[0] / "best"), "--store", str(tmp_path / "nostore")]) == 2
    assert "no dataset store at" in capsys.readouterr().err


def test_a_store_of_another_geometry_is_refused(trained, tmp_path, capsys):
    other = cached_training_store(num_costmaps=2, augment=False, cells=12)
    assert main(["calibrate", str(trained[0] / "best"), "--store", other, "--split", "all"]) == 2
    error = capsys.readouterr().err
    assert "does not fit the checkpoint: its observation is" in error
    assert np.isfinite(read_manifest(trained[0] / "best")[1].delta)
