"""Shared pieces of the datagen tests: tiny specs, a bad-costmap files job, and store comparisons."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from orncbf.costmaps import robot_cells
from pipelines.datagen.validation import parse_spec
from schemas.datagen import JobSpec
from schemas.spec_file import read_spec_file

REPO = Path(__file__).resolve().parents[2]
SPECS = REPO / "specs"
TINY = SPECS / "dubins_tiny.yaml"
# The only array whose bytes differ between two runs of one spec: wall time.
WALL_TIME_ARRAYS = ("solve_seconds",)


def spec_data(preset: str = "dubins_tiny", **updates: Any) -> dict[str, Any]:
    """A preset as a dict, with dotted-path updates, e.g. `spec_data(**{"solver.max_time": 1.0})`."""
    data = copy.deepcopy(read_spec_file(SPECS / f"{preset}.yaml"))
    for path, value in updates.items():
        node = data
        *parents, leaf = path.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
    return data


def tiny_spec(preset: str = "dubins_tiny", **updates: Any) -> JobSpec:
    return parse_spec(spec_data(preset, **updates))


def files_job(directory: Path, bad_costmap: int | None = 1, count: int = 3) -> JobSpec:
    """Dubins on `count` whole 2.4 m .npy costmaps (one per shard); costmap `bad_costmap` has an
    obstacle on the robot, which sampling refuses, so its shard fails and the others do not."""
    directory.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    paths = []
    for k in range(count):
        occupancy = np.zeros((20, 20), dtype=bool)
        occupancy[rng.integers(0, 5) : 3 + rng.integers(5, 8), 14:17] = True  # a box off the robot
        if k == bad_costmap:
            occupancy |= robot_cells(occupancy.shape)
        np.save(directory / f"map_{k}.npy", occupancy)
        paths.append(str(directory / f"map_{k}.npy"))
    costmaps = {"source": "files", "count": count, "size_m": 2.4, "resolution": 0.12, "window": "whole", "paths": paths}
    return parse_spec(spec_data("dubins_tiny", costmaps=costmaps, **{"shards.size": 1, "name": "files_job"}))


def stored_files(root: Path) -> dict[str, bytes]:
    """Every stored object except the root attributes (created/finished times) and wall times."""
    files = {}
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root).as_posix()
        if path.is_dir() or relative == "zarr.json" or relative.split("/")[0] in WALL_TIME_ARRAYS:
            continue
        files[relative] = path.read_bytes()
    return files


def assert_same_store(store: Path, reference: Path) -> None:
    """Byte-identical objects, wall times aside (whose presence is still checked)."""
    mine, theirs = stored_files(store), stored_files(reference)
    assert sorted(mine) == sorted(theirs)
    differing = [name for name in mine if mine[name] != theirs[name]]
    assert not differing, f"objects that differ: {differing[:10]}"
    seconds = zarr.open_group(store, mode="r")["solve_seconds"][:]
    assert np.all(np.isfinite(seconds) & (seconds >= 0))


def assert_done_shards_are_complete(store: Path, reference: Path) -> list[int]:
    """Every shard marked done holds exactly the reference's data; returns the done shards."""
    root, expected = zarr.open_group(store, mode="r"), zarr.open_group(reference, mode="r")
    done = np.flatnonzero(root["shard_done"][:]).tolist()
    samples_per_shard = root["converged"].chunks[0]
    for k in done:
        region = slice(k * samples_per_shard, (k + 1) * samples_per_shard)
        for name in ("occupancy", "sdf", "value", "source_index", "transform", "converged", "final_time", "last_delta"):
            np.testing.assert_array_equal(root[name][region], expected[name][region], err_msg=f"shard {k} {name}")
        assert np.all(np.isfinite(root["solve_seconds"][region])), f"shard {k} solve_seconds"
    return done


def start_driver(spec: Path, store: Path, *arguments: str) -> subprocess.Popen:
    """`orncbf datagen run` in a child process, its stderr in `<store>.log`."""
    command = [sys.executable, "-m", "orncbf_cli", "datagen", "run", str(spec), "--store", str(store)]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    with open(f"{store}.log", "wb") as log:
        return subprocess.Popen([*command, *arguments, "--no-progress"], env=env, cwd=REPO, stderr=log)


def wait_for_shards(store: Path, at_least: int, deadline: float, process: subprocess.Popen) -> int:
    """Poll the store's completion records until `at_least` shards are done; returns how many."""
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"the driver exited early: {Path(f'{store}.log').read_text()[-2000:]}")
        try:
            done = int(zarr.open_group(store, mode="r")["shard_done"][:].sum())
        except (FileNotFoundError, KeyError, ValueError):
            done = 0
        if done >= at_least:
            return done
        time.sleep(0.05)
    raise AssertionError("no shard completed in time")
