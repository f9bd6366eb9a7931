"""Two drivers on one store: the owner lock in `orncbf datagen run`, −1 in a done shard, `status --verify`."""

import json
import time

import numpy as np
import pytest
import yaml
import zarr

from orncbf.store import DatasetReader, StoreError, create_store
from orncbf.store.owner_lock import LOCK_NAME, OwnerLock
from orncbf_cli.main import main
from tests.orncbf.test_store import SPEC, random_shard, tiny_layout
from tests.pipelines.test_datagen_spec import SPECS


def finite_store(path):
    layout = tiny_layout()
    store = create_store(path, layout, SPEC)
    for k in range(layout.num_shards):
        arrays = random_shard(layout, k, seed=k)
        store.write_shard(k, {n: np.nan_to_num(a, nan=0.5, posinf=1.0, neginf=-1.0) for n, a in arrays.items()})
    return layout


def corrupt(path, layout, field, shard_index, value):
    region = layout.shard_region(shard_index)
    array = zarr.open_group(str(path), mode="r+")[field]
    values = array[region]
    values[1] = value
    array[region] = values


def status_verify(path, capsys):
    code = main(["datagen", "status", "--store", str(path), "--verify"])
    captured = capsys.readouterr()
    return code, json.loads(captured.out), captured.err


def test_verify_passes_a_good_store_and_names_every_bad_shard(tmp_path, capsys):
    layout = finite_store(tmp_path / "d.zarr")
    code, status, _ = status_verify(tmp_path / "d.zarr", capsys)
    assert code == 0 and status["verify"]["shards_checked"] == 3 and status["verify"]["problems"] == []

    corrupt(tmp_path / "d.zarr", layout, "sdf", 1, np.nan)
    corrupt(tmp_path / "d.zarr", layout, "source_index", 2, -1)
    code, status, error = status_verify(tmp_path / "d.zarr", capsys)
    assert code == 1
    problems = status["verify"]["problems"]
    assert len(problems) == 2
    assert problems[0].startswith("shard 1 sdf: 1 of 16 samples hold NaN or ±inf (first: sample 17)")
    assert problems[1].startswith("shard 2 source_index: 1 of 8 samples wrong (sample 33 holds -1, expected 4")
    assert "2 problem(s) in done shards" in error and "Traceback" not in error


def test_a_done_shard_with_source_index_minus_1_is_a_store_error(tmp_path):
    layout = finite_store(tmp_path / "d.zarr")
    corrupt(tmp_path / "d.zarr", layout, "source_index", 2, -1)
    reader = DatasetReader(tmp_path / "d.zarr")
    with pytest.raises(StoreError, match=r"is corrupt: shard\(s\) \[2\] are marked done but hold 1 samples"):
        reader.split(0.2, seed=0)
    with pytest.raises(StoreError, match=r"status --verify"):
        reader.read(np.arange(len(reader)))
    assert len(DatasetReader(tmp_path / "d.zarr", include_incomplete=True).source_indices()) == 40  # unwritten: fine


def one_shard_spec(tmp_path):
    data = yaml.safe_load((SPECS / "dubins_tiny.yaml").read_text())
    data["costmaps"]["count"] = 1
    data["shards"] = {"size": 1}
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_second_driver_is_refused_and_a_stale_lock_taken_over(tmp_path, capsys):
    spec, store = one_shard_spec(tmp_path), tmp_path / "store"
    run = ["datagen", "run", str(spec), "--store", str(store), "--in-process", "--no-progress"]
    held = OwnerLock.acquire(str(store), heartbeat_s=0)  # a driver that is running
    assert main(run) == 2
    error = capsys.readouterr().err
    assert "is being written by another driver" in error and error.count("\n") == 1
    assert {p.name for p in store.iterdir()} == {LOCK_NAME}  # nothing was created

    time.sleep(1.2)  # ... and then stopped beating
    assert main([*run, "--stale-lock-after", "1"]) == 0
    error = capsys.readouterr().err
    assert "took over the stale owner lock" in error and "stale after 1 s" in error
    assert DatasetReader(store).shards == (0,)
    assert not (store / LOCK_NAME).exists()  # released at the end
    with pytest.raises(StoreError, match="lost the owner lock"):
        held.refresh() or held.check()
