"""`orncbf train` and `orncbf plot` end to end, and a training process SIGKILLed mid-run
that resumes with --resume to exactly the weights of an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from PIL import Image

from orncbf.checkpoints.load import load_checkpoint
from orncbf.store import DatasetReader
from orncbf.training import fit
from orncbf.training.log import LOG_NAME, read_log
from orncbf.training.schedule import learning_rate
from orncbf_cli.main import main
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec

REPO = Path(__file__).parents[2]
torch.set_num_threads(1)  # the killed subprocess runs with one thread too: same arithmetic, same bits


@pytest.fixture(scope="module")
def store():
    return cached_training_store()


def write_spec(path: Path, **overrides) -> Path:
    path.write_text(json.dumps(tiny_spec(**overrides)))
    return path


def test_an_invalid_spec_lists_every_problem_and_exits_2(tmp_path, store, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text("epochs: 0\nloss: {name: l1}\nbatch_size: 16\nlearning_rate: 0.1\n")
    assert main(["train", str(spec), "--store", store, "--out", str(tmp_path / "run")]) == 2
    error = capsys.readouterr().err
    assert "3 problems" in error
    assert "epochs: Input should be greater than or equal to 1 (got 0)" in error
    assert "loss.name: Input should be 'rwmse' or 'mse' (got 'l1')" in error
    assert "learning_rate: unknown field; accepted: [" in error
    assert not (tmp_path / "run").exists()


def test_train_then_plot(tmp_path, store, capsys):
    spec = write_spec(tmp_path / "spec.json", epochs=2, tensorboard=True)
    out = tmp_path / "run"
    assert main(["train", str(spec), "--store", store, "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["epochs"] == 2 and result["best"] == str(out / "best")
    assert {p.name for p in out.iterdir()} >= {"best", "last", LOG_NAME}
    if (out / "tensorboard").exists():  # a SummaryWriter was importable
        assert any((out / "tensorboard").iterdir())
    figure = tmp_path / "figures" / "h.png"
    assert main(["plot", str(out / "best"), "--store", store, "--sample", "5", "--out", str(figure)]) == 0
    for path in (figure, figure.with_name("h_curves.png")):
        with Image.open(path) as image:
            assert image.format == "PNG" and image.size[0] > 400
    assert main(["plot", str(out / "best"), "--store", store, "--sample", "999", "--out", str(figure)]) == 2
    assert "--sample 999 is outside the store's samples 0..47" in capsys.readouterr().err


def last_epoch(out: Path) -> int | None:
    """The epoch of the complete `last` checkpoint, if any (tolerating a swap in progress)."""
    for name in ("last", "last.previous"):
        try:
            return json.loads((out / name / "manifest.json").read_text())["epoch"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            continue
    return None


def test_a_sigkilled_run_resumes_at_the_right_epoch_and_learning_rate(tmp_path, store):
    overrides = {"epochs": 10, "points_per_sample": 40, "schedule": {"milestones": [4, 7], "gamma": 0.5}}
    spec_path = write_spec(tmp_path / "spec.json", **overrides)
    out = tmp_path / "run"
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "orncbf_cli", "train", str(spec_path), "--store", store, "--out", str(out)]
    with open(tmp_path / "stderr.txt", "w") as stderr:
        process = subprocess.Popen(command, cwd=REPO, env=environment, stdout=subprocess.DEVNULL, stderr=stderr)
        deadline = time.monotonic() + 300
        while process.poll() is None and (last_epoch(out) or 0) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
    assert process.returncode == -signal.SIGKILL, (tmp_path / "stderr.txt").read_text()[-2000:]
    killed_at = last_epoch(out)
    assert killed_at is not None and 1 <= killed_at < 9

    assert main(["train", str(spec_path), "--store", store, "--out", str(out), "--resume"]) == 0
    log = read_log(out / LOG_NAME)
    assert [r["epoch"] for r in log] == list(range(10))
    for record in log:
        assert record["learning_rate"] == learning_rate(1e-3, (4, 7), 0.5, record["epoch"])
    spec = parse_train_spec(tiny_spec(**overrides))
    uninterrupted = fit(spec, DatasetReader(store), tmp_path / "whole", progress=False)
    whole, resumed = load_checkpoint(uninterrupted.last).model, load_checkpoint(out / "last").model
    for name, tensor in whole.state_dict().items():
        assert torch.equal(resumed.state_dict()[name], tensor), name
    assert [r["val_loss"] for r in log] == [r["val_loss"] for r in uninterrupted.records]
