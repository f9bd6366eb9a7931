"""Checkpoints: bit-exact round trips, refusal of altered/truncated/missing files, no pickle, atomic writes."""

import hashlib
import json
import pickle
import struct
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from orncbf.checkpoints.format import MANIFEST, TRAINING_JSON, TRAINING_TENSORS, WEIGHTS, CheckpointError
from orncbf.checkpoints.load import load_checkpoint, load_training_state
from orncbf.checkpoints.manifest import TrainingRecord
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.records import DatasetRecord
from orncbf.checkpoints.training_state import TrainingState
from orncbf.checkpoints.write import write_checkpoint
from orncbf.dynamics import DubinsCar
from orncbf.grid import StateGrid
from orncbf.model import CBFModel, HyperNetworkConfig, MainNetworkSpec, ModelConfig
from tests.orncbf.untrained_checkpoints import untrained_geometry

GRID = StateGrid.for_costmap(DubinsCar(), (12, 12, 8), 0.1)
SMALL = HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=16)
RECORD = TrainingRecord(
    geometry=untrained_geometry(costmap_shape=(12, 12), resolution=0.1, patch=(4, 4)).record(),
    dataset=DatasetRecord("memory://x", "sha256:0"),
    metrics={"val_loss": 0.5},
)


def small_model(variant="orn", seed=0):
    torch.manual_seed(seed)
    return CBFModel(ModelConfig(variant, MainNetworkSpec.for_state_grid(GRID, patch=(4, 4)), SMALL))


def inputs(seed=1):
    generator = torch.Generator().manual_seed(seed)
    sdf = torch.randn((2, 12, 12), generator=generator) * 0.3
    states = torch.rand((2, 50, 3), generator=generator) - 0.5
    return sdf, states, torch.tensor([-0.6, -0.6]), 0.1


def trained_optimizer(model, steps=3):
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    for k in range(steps):
        h = model(*inputs(seed=10 + k))
        optimizer.zero_grad()
        h.square().mean().backward()
        optimizer.step()
    return optimizer


@pytest.fixture
def checkpoint_dir(tmp_path):
    model = small_model()
    optimizer = trained_optimizer(model)
    return write_checkpoint(tmp_path / "last", model, RECORD, TrainingState(3, 1e-3, 0.5, optimizer.state_dict()))


@pytest.mark.parametrize("variant", ["orn", "on"])
def test_round_trip_is_bit_exact(tmp_path, variant):
    model = small_model(variant)
    write_checkpoint(tmp_path / "best", model, RECORD)
    loaded = load_checkpoint(tmp_path / "best")
    assert loaded.model.config == model.config
    for name, tensor in model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[name], tensor), name
    with torch.no_grad():
        assert torch.equal(loaded.model(*inputs()), model.eval()(*inputs()))
    assert loaded.manifest.variant == variant
    assert loaded.manifest.dataset == RECORD.dataset


def test_manifest_hashes_every_file_and_records_versions(checkpoint_dir):
    manifest = json.loads((checkpoint_dir / MANIFEST).read_text())
    assert set(manifest["files"]) == {WEIGHTS, TRAINING_TENSORS, TRAINING_JSON}
    assert {p.name for p in checkpoint_dir.iterdir()} == {*manifest["files"], MANIFEST}
    for name, entry in manifest["files"].items():
        data = (checkpoint_dir / name).read_bytes()
        assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    assert {"torch", "safetensors", "numpy", "python"} <= set(manifest["package_versions"])
    assert manifest["created"].endswith("+00:00")
    assert ModelConfig.from_dict(manifest["model"]) == small_model().config


def test_training_state_resumes_the_optimizer_exactly(tmp_path):
    model = small_model()
    optimizer = trained_optimizer(model)
    write_checkpoint(tmp_path / "last", model, RECORD, TrainingState(3, 1e-3, None, optimizer.state_dict()))
    checkpoint, state = load_training_state(tmp_path / "last")
    assert (state.epoch, state.learning_rate, state.best_val_loss) == (3, 1e-3, None)
    resumed = small_model(seed=99)
    resumed.load_state_dict(checkpoint.model.state_dict())
    resumed_optimizer = torch.optim.Adam(resumed.parameters(), lr=1e-3)
    resumed_optimizer.load_state_dict(state.optimizer)
    # One more step on both: the original and the resumed run take the identical step.
    for m, o in ((model, optimizer), (resumed, resumed_optimizer)):
        o.zero_grad()
        m.train()(*inputs(seed=42)).square().mean().backward()
        o.step()
    for name, tensor in model.state_dict().items():
        assert torch.equal(resumed.state_dict()[name], tensor), name


def test_a_checkpoint_without_training_state_cannot_resume(tmp_path):
    write_checkpoint(tmp_path / "best", small_model(), RECORD)
    with pytest.raises(CheckpointError, match="holds no training state"):
        load_training_state(tmp_path / "best")


def flip_one_byte(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda d: flip_one_byte(d / WEIGHTS, -3), "weights.safetensors: sha256 does not match"),
        (lambda d: (d / WEIGHTS).write_bytes((d / WEIGHTS).read_bytes()[:-100]), "truncated or altered"),
        (lambda d: (d / TRAINING_TENSORS).unlink(), "training_state.safetensors: missing"),
        (lambda d: (d / MANIFEST).unlink(), "manifest.json: missing"),
        (lambda d: (d / MANIFEST).write_text((d / MANIFEST).read_text()[:200]), "not valid JSON"),
        (
            lambda d: (d / MANIFEST).write_text((d / MANIFEST).read_text().replace('"orn"', '"on"')),
            "do not match manifest_sha256",
        ),
    ],
    ids=["flipped-byte", "truncated", "missing-file", "missing-manifest", "truncated-manifest", "edited-manifest"],
)
def test_damaged_checkpoints_are_refused(checkpoint_dir, damage, message):
    damage(checkpoint_dir)
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(checkpoint_dir)


def test_a_missing_directory_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint directory"):
        load_checkpoint(tmp_path / "nothing")


def test_files_are_only_json_and_safetensors(checkpoint_dir):
    for path in checkpoint_dir.iterdir():
        data = path.read_bytes()
        assert not data.startswith(b"\x80"), f"{path.name} looks like a pickle"
        if path.suffix == ".json":
            json.loads(data)
        else:
            assert path.suffix == ".safetensors"
            (header_size,) = struct.unpack("<Q", data[:8])  # safetensors: u64 header length, then a JSON header
            json.loads(data[8 : 8 + header_size])


def test_loading_unpickles_nothing(checkpoint_dir, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("a checkpoint load tried to unpickle")

    class RefusingUnpickler:
        def __init__(self, *args, **kwargs):
            refuse()

    for name in ("load", "loads"):
        monkeypatch.setattr(pickle, name, refuse)
    monkeypatch.setattr(pickle, "Unpickler", RefusingUnpickler)
    monkeypatch.setattr(torch, "load", refuse)
    checkpoint, state = load_training_state(checkpoint_dir)
    assert state.epoch == 3
    assert checkpoint.model.config.variant == "orn"


def test_rewriting_replaces_the_checkpoint_atomically(tmp_path):
    first, second = small_model(seed=0), small_model(seed=1)
    write_checkpoint(tmp_path / "last", first, RECORD)
    write_checkpoint(tmp_path / "last", second, replace(RECORD, epoch=1))
    loaded = load_checkpoint(tmp_path / "last")
    assert loaded.manifest.epoch == 1
    assert all(torch.equal(loaded.model.state_dict()[k], v) for k, v in second.state_dict().items())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last"]  # no temporary or .previous left


def test_a_crash_between_the_renames_leaves_the_previous_checkpoint_readable(tmp_path):
    write_checkpoint(tmp_path / "last", small_model(), RECORD)
    (tmp_path / "last").rename(tmp_path / "last.previous")  # the state right after the first rename
    directory, manifest, _ = read_manifest(tmp_path / "last")
    assert directory.name == "last.previous"
    assert load_checkpoint(tmp_path / "last").model.config == small_model().config


def test_a_manifest_naming_files_outside_the_checkpoint_is_refused_before_reading(tmp_path):
    from orncbf.checkpoints.manifest import manifest_sha256
    from tests.orncbf.untrained_checkpoints import write_untrained_checkpoint

    directory = write_untrained_checkpoint(tmp_path / "ckpt", hidden=(8,))
    secret = tmp_path / "secret.txt"
    secret.write_text("not yours")
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest["files"]["../secret.txt"] = {"sha256": hashlib.sha256(b"not yours").hexdigest(), "bytes": 9}
    manifest["manifest_sha256"] = manifest_sha256(manifest)
    (directory / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match="file name '../secret.txt' is refused"):
        read_manifest(directory)
