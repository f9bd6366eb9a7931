"""A non-finite loss never ships a NaN model: diverging steps are skipped and a run that keeps
diverging stops with an error (exit 2); non-finite weights are neither written nor loaded; a store
holding implausibly large (finite) values is refused when it is read, naming the field."""

import hashlib
import json
import shutil

import numpy as np
import pytest
import torch
import zarr
from safetensors.torch import load as load_safetensors
from safetensors.torch import save as save_safetensors

from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.write import write_checkpoint
from orncbf.store import DatasetReader, StoreError
from orncbf.training import DatasetGeometry, TrainingError, fit
from orncbf.training.batches import BatchSource
from orncbf_cli.main import main
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec
from tests.services.servers import small_checkpoint


@pytest.fixture(scope="module")
def store():
    return cached_training_store()


def all_finite(checkpoint_directory):
    return all(torch.isfinite(t).all() for t in load_checkpoint(checkpoint_directory).model.state_dict().values())


def test_a_diverging_run_stops_with_an_error_and_leaves_no_non_finite_weights(store, tmp_path):
    # Adam's first step moves every weight by ~lr: with lr 1e30 the next losses overflow.
    spec = parse_train_spec(tiny_spec(epochs=3, batch_size=4, optimizer={"lr": 1e30}))
    with pytest.raises(TrainingError, match="non-finite training loss"):
        fit(spec, DatasetReader(store), tmp_path, progress=False)
    for name in ("best", "last"):
        if (tmp_path / name).exists():
            assert all_finite(tmp_path / name), name
    assert not list(tmp_path.glob(".*tmp-*"))


def test_orncbf_train_exits_2_on_a_diverging_run(store, tmp_path, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(tiny_spec(epochs=3, batch_size=4, optimizer={"lr": 1e30})))
    code = main(["train", str(spec), "--store", store, "--out", str(tmp_path / "run")])
    stderr = capsys.readouterr().err
    assert code == 2 and "non-finite training loss" in stderr


def test_non_finite_weights_are_never_written(tmp_path):
    good = load_checkpoint(small_checkpoint(tmp_path / "good"))
    model = good.model
    with torch.no_grad():
        next(model.parameters()).view(-1)[0] = float("nan")
    with pytest.raises(CheckpointError, match="non-finite"):
        write_checkpoint(tmp_path / "bad", model, good.manifest)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good"]


def test_a_checkpoint_with_non_finite_weights_is_refused_when_loaded(tmp_path):
    directory = small_checkpoint(tmp_path / "ckpt")
    weights = load_safetensors((directory / "weights.safetensors").read_bytes())
    name = sorted(weights)[0]
    weights[name].view(-1)[0] = float("inf")
    data = save_safetensors(weights, metadata={"format": "orncbf.checkpoint/v1"})
    (directory / "weights.safetensors").write_bytes(data)
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest["files"]["weights.safetensors"] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":")).encode()
    manifest = {**body, "manifest_sha256": hashlib.sha256(canonical).hexdigest()}
    (directory / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match=f"non-finite.*{name}"):
        load_checkpoint(directory)


@pytest.mark.parametrize("field", ["value", "sdf"])
def test_a_store_with_an_implausible_magnitude_is_refused_naming_the_field(store, tmp_path, field):
    copy = tmp_path / "store"
    shutil.copytree(store, copy)
    array = zarr.open_group(str(copy), mode="r+")[field]
    array[(0,) * array.ndim] = np.float32(3e38)  # finite, so a finiteness check alone lets it through
    reader = DatasetReader(str(copy))
    position = int(np.flatnonzero(reader.sample_indices == 0)[0])
    source = BatchSource(reader, DatasetGeometry.from_reader(reader))
    with pytest.raises(StoreError, match=f"field '{field}'.*3e\\+38.*\\[{position}\\]"):
        next(source.validation(np.array([position]), 1))
    assert next(source.validation(np.array([position + 1]), 1)).value.shape[0] == 1  # other samples still read
    spec = parse_train_spec(tiny_spec(epochs=1))
    with pytest.raises(StoreError, match=f"field '{field}'"):
        fit(spec, reader, tmp_path / "run", progress=False)


def test_the_magnitude_bound_leaves_a_real_store_alone(store):
    reader = DatasetReader(store)
    source = BatchSource(reader, DatasetGeometry.from_reader(reader))
    assert sum(len(batch.positions) for batch in source.validation(np.arange(len(reader)), 16)) == len(reader)
