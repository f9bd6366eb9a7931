"""The hypernetwork's training precision: bf16 trains to a finite float32 checkpoint, a device
without native bf16 refuses it in one line (and `auto` falls back to float32 there), and a
resume may change it."""

import pytest
import torch

import orncbf.training.precision as precision_module
from orncbf.checkpoints.load import load_checkpoint
from orncbf.store import DatasetReader
from orncbf.training import TrainingError, fit
from orncbf.training.precision import native_bf16, resolve_precision
from schemas.train import TrainSpecError, parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec

CPU = torch.device("cpu")


@pytest.fixture(scope="module")
def reader():
    return DatasetReader(cached_training_store())


@pytest.fixture
def without_native_bf16(monkeypatch):
    monkeypatch.setattr(precision_module, "native_bf16", lambda device: False)


@pytest.mark.skipif(not native_bf16(CPU), reason="this CPU has no native bf16 (AVX512-BF16 or AMX)")
def test_bf16_trains_to_a_finite_float32_checkpoint(reader, tmp_path):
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
    assert "use 'auto' or 'float32'" in message
    assert not (tmp_path / "last").exists()


def test_auto_falls_back_to_float32_without_native_bf16(reader, tmp_path, without_native_bf16):
    records = fit(parse_train_spec(tiny_spec(epochs=1)), reader, tmp_path, progress=False).records
    assert [r["precision"] for r in records] == ["float32"]


def test_auto_is_bf16_only_on_a_cpu_with_native_bf16(monkeypatch):
    monkeypatch.setattr(precision_module, "native_bf16", lambda device: True)
    assert resolve_precision("auto", CPU) == "bf16"
    assert resolve_precision("auto", torch.device("cuda")) == "float32"  # not measured on a GPU
    assert resolve_precision("bf16", torch.device("cuda")) == "bf16"
    assert resolve_precision("float32", CPU) == "float32"


def test_a_resume_may_change_the_precision(reader, tmp_path):
    fit(parse_train_spec(tiny_spec(epochs=1, precision="float32")), reader, tmp_path, progress=False)
    resumed = fit(
        parse_train_spec(tiny_spec(epochs=2, precision="auto")), reader, tmp_path, resume=True, progress=False
    )
    assert [r["epoch"] for r in resumed.records] == [1]


def test_a_bad_precision_names_the_field_and_the_accepted_values():
    with pytest.raises(TrainSpecError) as caught:
        parse_train_spec({"precision": "fp16"})
    assert "precision: Input should be 'auto', 'float32' or 'bf16' (got 'fp16')" in str(caught.value)
