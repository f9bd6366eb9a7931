"""Ray Train with 2 CPU workers (DDP over gloo) against one in-process worker on the same data.

Tolerance. Both runs see the same samples, the same point subsets and the same initial
weights, and the scaled worker losses make the averaged DDP gradient equal to the
single-process gradient (shown exactly in float64 in tests/orncbf/test_training_data.py).
What remains is float32 summation order: two batch-of-4 forward passes instead of one
batch-of-8, and the all-reduce's sum. That moves losses by ~1e-6 relative after a few Adam
steps (measured: 5e-7); we allow 1e-4 relative for losses and RMSEs, and for the
classification counts a difference of at most 0.1% of the points (a point whose h sits
within rounding of 0 may flip; measured: none did).
"""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from orncbf.store import DatasetReader
from orncbf.training import fit
from orncbf.training.log import LOG_NAME, read_log
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec

LOSS_RTOL = 1e-4
COUNT_FRACTION = 1e-3
REPO = Path(__file__).parents[2]
COUNTS = ("val_true_safe", "val_false_safe", "val_false_unsafe", "val_true_unsafe", "val_occupied_nonnegative")


def test_two_ray_workers_match_one_process(tmp_path):
    torch.set_num_threads(1)
    store = cached_training_store()
    overrides = {"epochs": 2, "points_per_sample": 40}
    spec_path = tmp_path / "spec.json"
    spec_path.write_text(json.dumps(tiny_spec(**overrides)))
    one = fit(parse_train_spec(tiny_spec(**overrides)), DatasetReader(store), tmp_path / "one", progress=False).records

    # In a subprocess, as a user runs it: Ray then shares no process with this session's JAX
    # (Ray's preexec_fn forks would trip JAX's fork warning) and leaves nothing running here.
    command = [sys.executable, "-m", "orncbf_cli", "train", str(spec_path), "--store", store]
    command += ["--out", str(tmp_path / "two"), "--workers", "2"]
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    finished = subprocess.run(command, cwd=REPO, env=environment, capture_output=True, text=True, timeout=400)
    assert finished.returncode == 0, finished.stderr[-3000:]
    assert "epoch 2/2" in finished.stderr  # rank 0 prints the epoch lines: the workers' output is forwarded
    two = read_log(tmp_path / "two" / LOG_NAME)
    assert [r["epoch"] for r in two] == [0, 1]
    for a, b in zip(one, two, strict=True):
        for name in ("train_loss", "val_loss", "val_rmse", "val_near_zero_rmse"):
            assert b[name] == pytest.approx(a[name], rel=LOSS_RTOL), name
        assert b["val_points"] == a["val_points"] and b["val_occupied_points"] == a["val_occupied_points"]
        for name in COUNTS:
            assert abs(b[name] - a[name]) <= COUNT_FRACTION * a["val_points"], name
        assert b["val_occupied_nonnegative"] == 0


# The trainer's connection (pipelines/training/ray_train.py), in a fresh interpreter.
CONNECT = """
import sys

import ray

from pipelines.training.ray_train import connect

assert connect(None, workers=3, cpus_per_worker=1.0)  # started here, so this process disconnects
try:
    assert ray.get_runtime_context().gcs_address != sys.argv[1]  # its own cluster
    assert ray.cluster_resources()["CPU"] >= 3  # sized for the workers asked for
    assert not connect(None, workers=3, cpus_per_worker=1.0)  # a connected driver: used as is
finally:
    ray.shutdown()
print("own cluster")
"""


def test_without_an_address_training_starts_its_own_cluster_and_never_joins_a_stray_one():
    # RAY_ADDRESS names a cluster nobody runs, as a stray `ray start` is found: the trainer
    # starts the embedded cluster through pipelines/ray_cluster.py, as datagen and evaluation
    # do, where a bare `ray.init()` tries to join the stray one (and hangs for minutes).
    stray = f"127.0.0.1:{unused_port()}"
    environment = {**os.environ, "RAY_ADDRESS": stray, "PYTHONPATH": str(REPO)}
    command = [sys.executable, "-c", CONNECT, stray]
    done = subprocess.run(command, cwd=REPO, env=environment, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == "own cluster"


def unused_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])
