"""Writing a checkpoint directory, atomically.

Files go to a temporary sibling directory, are fsynced, and the directory is renamed
into place. A directory cannot be renamed over a non-empty one, so an existing
checkpoint first moves aside to `<name>.previous` (removed once the new one is in place);
a reader finding only `<name>.previous` takes it (`read.resolve_checkpoint`).
"""

from __future__ import annotations

import glob
import os
import shutil
import sys
import uuid
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path

from orncbf.checkpoints.format import MANIFEST, PREVIOUS_SUFFIX, WEIGHTS, CheckpointError, json_bytes, sha256
from orncbf.checkpoints.manifest import CheckpointManifest, TrainingRecord
from orncbf.checkpoints.margin import SafetyMargin
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.records import FileRecord
from orncbf.checkpoints.training_state import TrainingState, training_state_files
from orncbf.checkpoints.weights import non_finite_tensors, tensor_bytes
from orncbf.model import CBFModel
from orncbf.provenance import installed_versions

STAGING_PREFIX = ".{name}.tmp-"  # + 8 hex digits: where a write is assembled before its rename
RECORDED_PACKAGES = ("orncbf", "torch", "numpy", "safetensors", "scipy", "jax", "hj_reachability", "zarr")


def write_checkpoint(
    directory: str | os.PathLike[str],
    model: CBFModel,
    record: TrainingRecord,
    training_state: TrainingState | None = None,
) -> Path:
    """Write `model` with `record` (sealed into its manifest: model arguments, files, versions,
    time and hash are added) to `directory`, atomically replacing a checkpoint already there."""
    final = Path(directory)
    final.parent.mkdir(parents=True, exist_ok=True)
    weights = model.state_dict()
    if bad := non_finite_tensors(weights):
        raise CheckpointError(f"{final}: not written, the model has non-finite (NaN or infinite) weights in {bad[:5]}")
    files = {WEIGHTS: tensor_bytes(weights)}
    if training_state is not None:
        files.update(training_state_files(training_state))
    manifest = CheckpointManifest.sealed(
        record,
        model=model.config,
        files={name: FileRecord(sha256(data), len(data)) for name, data in files.items()},
        created=datetime.now(UTC).isoformat(timespec="seconds"),
        package_versions=package_versions(),
    )
    _write_atomically(final, {**files, MANIFEST: json_bytes(manifest.to_dict())})
    return final


def update_manifest(path: str | os.PathLike[str], *, margin: SafetyMargin) -> Path:
    """Rewrite the verified checkpoint at `path` with `margin` in its manifest, every other file
    kept byte for byte; atomic like `write_checkpoint`. The manifest hash, and so the
    checkpoint's id, changes with it."""
    _, manifest, files = read_manifest(path)
    final = Path(path)  # also where a crash left only `.previous` (read from there)
    updated = manifest.resealed(margin=margin)
    _write_atomically(final, {**files, MANIFEST: json_bytes(updated.to_dict())})
    return final


def package_versions() -> dict[str, str]:
    return {"python": sys.version.split()[0], **installed_versions(RECORDED_PACKAGES)}


def sweep_staging(final: Path) -> list[Path]:
    """Remove the staging directories that killed writes of `final` left behind (each a full-size
    copy); one writer owns a checkpoint directory, so any staging sibling is stale."""
    swept = sorted(final.parent.glob(f"{glob.escape(STAGING_PREFIX.format(name=final.name))}*"))
    for stale in swept:
        shutil.rmtree(stale, ignore_errors=True)
    return swept


def _write_atomically(final: Path, files: Mapping[str, bytes]) -> None:
    """Every file into a fresh staging directory beside `final`, synced, then swapped into place."""
    sweep_staging(final)
    staging = final.with_name(f"{STAGING_PREFIX.format(name=final.name)}{uuid.uuid4().hex[:8]}")
    staging.mkdir()
    try:
        for name, data in files.items():
            _write_synced(staging / name, data)
        _fsync_directory(staging)
        _swap_into_place(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def _swap_into_place(staging: Path, final: Path) -> None:
    previous = final.with_name(final.name + PREVIOUS_SUFFIX)
    if final.exists():
        shutil.rmtree(previous, ignore_errors=True)
        os.rename(final, previous)
    os.rename(staging, final)
    _fsync_directory(final.parent)
    shutil.rmtree(previous, ignore_errors=True)


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def _fsync_directory(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
