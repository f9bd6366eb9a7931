"""`compile: true`: the compiled training forward trains what the eager one trains (up to
rounding) into the same kind of checkpoint, and a run it cannot take is refused in one line."""

import pytest
import torch

import orncbf.training.compiled as compiled_module
from orncbf.checkpoints.load import load_checkpoint
from orncbf.store import DatasetReader
from orncbf.training import TrainingError, fit
from schemas.train import TrainSpecError, parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec


@pytest.fixture(scope="module")
def reader():
    return DatasetReader(cached_training_store())


# inductor imports torch.utils.mkldnn, which defines TorchScript modules at import time
@pytest.mark.filterwarnings("ignore:`torch.jit.script_method` is deprecated:DeprecationWarning")
def test_a_compiled_run_trains_what_the_eager_one_trains(reader, tmp_path):
    spec = tiny_spec(epochs=2, points_per_sample=40)
    eager = fit(parse_train_spec(spec), reader, tmp_path / "eager", progress=False)
    compiled = fit(parse_train_spec({**spec, "compile": True}), reader, tmp_path / "compiled", progress=False)
    for mine, theirs in zip(compiled.records, eager.records, strict=True):
        for name in ("train_loss", "val_loss", "val_rmse", "val_near_zero_rmse"):
            assert mine[name] == pytest.approx(theirs[name], rel=1e-3), name
        assert mine["val_occupied_nonnegative"] == 0
    checkpoint, reference = load_checkpoint(compiled.last), load_checkpoint(eager.last)
    assert checkpoint.manifest.train_spec is not None and checkpoint.manifest.train_spec["compile"] is True
    weights, expected = checkpoint.model.state_dict(), reference.model.state_dict()
    assert list(weights) == list(expected)  # compiled in place: no wrapper prefix in the keys
    for name, tensor in weights.items():
        assert bool(torch.isfinite(tensor).all()), name
        torch.testing.assert_close(tensor, expected[name], rtol=0, atol=1e-3)


def test_compile_without_a_cpp_compiler_is_refused_in_one_line(reader, tmp_path, monkeypatch):
    monkeypatch.setattr(compiled_module.shutil, "which", lambda name: None)
    with pytest.raises(TrainingError) as caught:
        fit(parse_train_spec(tiny_spec(epochs=1, compile=True)), reader, tmp_path, progress=False)
    message = str(caught.value)
    assert "\n" not in message and message.startswith("compile = true needs a C++ compiler")
    assert f"inductor looks for {' or '.join(compiled_module.inductor_cpp_compilers())})" in message
    assert message.endswith("set compile: false")
    assert not (tmp_path / "last").exists()


def test_compile_with_several_workers_is_refused():
    with pytest.raises(TrainSpecError, match="compile = true trains one process only, got num_workers = 2"):
        parse_train_spec({"compile": True, "num_workers": 2})


def test_compile_auto_trains_eagerly_where_it_cannot_compile_and_says_why(reader, tmp_path, monkeypatch):
    monkeypatch.setattr(compiled_module.shutil, "which", lambda name: None)
    spec = tiny_spec(epochs=1)
    lines: list[str] = []
    auto = fit(
        parse_train_spec({**spec, "compile": "auto"}), reader, tmp_path / "auto", progress=False, on_notice=lines.append
    )
    assert lines == [
        "compile = auto: training eagerly, because compile = true needs a C++ compiler for torch.compile on "
        f"the CPU (inductor looks for {' or '.join(compiled_module.inductor_cpp_compilers())}); install one or "
        "set compile: false"
    ]
    eager = fit(parse_train_spec(spec), reader, tmp_path / "eager", progress=False)
    assert [r["train_loss"] for r in auto.records] == [r["train_loss"] for r in eager.records]  # the eager numbers
    manifest = load_checkpoint(auto.last).manifest
    assert manifest.train_spec is not None and manifest.train_spec["compile"] == "auto"


def test_compile_auto_with_several_workers_is_a_valid_spec():
    assert parse_train_spec({"compile": "auto", "num_workers": 2}).compile == "auto"
    with pytest.raises(TrainSpecError, match=r"compile: Input should be 'auto'"):
        parse_train_spec({"compile": "sometimes"})


def test_orncbf_train_says_on_stderr_when_compile_auto_trains_eagerly(reader, tmp_path, monkeypatch, capsys):
    import json

    from orncbf_cli.main import main

    monkeypatch.setattr(compiled_module.shutil, "which", lambda name: None)
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(tiny_spec(epochs=1, compile="auto", calibration=None)))
    assert main(["train", str(spec), "--store", reader.uri, "--out", str(tmp_path / "run")]) == 0
    notices = [line for line in capsys.readouterr().err.splitlines() if "compile = auto" in line]
    assert notices == [
        "orncbf train: compile = auto: training eagerly, because compile = true needs a C++ compiler for "
        f"torch.compile on the CPU (inductor looks for {' or '.join(compiled_module.inductor_cpp_compilers())}); "
        "install one or set compile: false"
    ]
