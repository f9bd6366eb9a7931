"""The hypernetwork's training precision: bf16 trains to a finite float32 checkpoint, a device
without native bf16 refuses it in one line, and a resume may change it."""

import pytest
import torch

import orncbf.training.precision as precision_module
from orncbf.checkpoints.load import load_checkpoint
from orncbf.store import DatasetReader
from orncbf.training import TrainingError, fit
from schemas.train import TrainSpecError, parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec


@pytest.fixture(scope="module")
def reader():
    return DatasetReader(cached_training_store())


@pytest.fixture
def native_bf16(monkeypatch):
    """This CPU counted as one with AVX512-BF16: torch's CPU autocast computes bf16 on any x86
    CPU (emulated where the instructions are missing), so the training path runs everywhere."""
    monkeypatch.setattr(precision_module, "native_bf16", lambda device: True)


@pytest.fixture
def without_native_bf16(monkeypatch):
    monkeypatch.setattr(precision_module, "native_bf16", lambda device: False)


def test_bf16_trains_to_a_finite_float32_checkpoint(reader, tmp_path, native_bf16):
    spec = parse_train_spec(tiny_spec(epochs=3, precision="bf16"))
    result = fit(spec, reader, tmp_path, progress=False)
    assert [r["precision"] for r in result.records] == ["bf16"] * 3
    assert result.records[-1]["train_loss"] < 0.5 * result.records[0]["train_loss"]
    assert all(r["val_occupied_nonnegative"] == 0 for r in result.records)  # orn's guarantee is precision-free
    checkpoint = load_checkpoint(result.last)
    assert checkpoint.manifest.train_spec is not None and checkpoint.manifest.train_spec["precision"] == "bf16"
    for name, tensor in checkpoint.model.state_dict().items():
        assert tensor.dtype == torch.float32 and bool(torch.isfinite(tensor).all()), name
    assert checkpoint.model.hypernetwork.training_precision == "float32"  # a run's setting, not the model's


def test_bf16_without_native_support_is_refused_in_one_line(reader, tmp_path, without_native_bf16):
    spec = parse_train_spec(tiny_spec(epochs=1, precision="bf16"))
    with pytest.raises(TrainingError) as caught:
        fit(spec, reader, tmp_path, progress=False)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("precision = 'bf16' needs native bf16 on the training device (cpu")
    assert message.endswith("use 'float32'")
    assert not (tmp_path / "last").exists()


def test_float32_is_the_default_and_needs_nothing(reader, tmp_path, without_native_bf16):
    records = fit(parse_train_spec(tiny_spec(epochs=1)), reader, tmp_path, progress=False).records
    assert [r["precision"] for r in records] == ["float32"]


class Crash(Exception):
    pass


def test_a_resume_may_change_the_precision(reader, tmp_path, native_bf16):
    def crash_after_epoch_0(record):
        raise Crash

    with pytest.raises(Crash):
        spec = parse_train_spec(tiny_spec(epochs=2))
        fit(spec, reader, tmp_path, progress=False, on_epoch=crash_after_epoch_0)
    resumed = fit(
        parse_train_spec(tiny_spec(epochs=2, precision="bf16")), reader, tmp_path, resume=True, progress=False
    )
    assert [(r["epoch"], r["precision"]) for r in resumed.records] == [(1, "bf16")]


def test_a_bad_precision_names_the_field_and_the_accepted_values():
    with pytest.raises(TrainSpecError) as caught:
        parse_train_spec({"precision": "fp16"})
    assert "precision: Input should be 'float32' or 'bf16' (got 'fp16')" in str(caught.value)
