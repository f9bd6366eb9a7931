"""Checkpoints from wherever they live: a local directory, an http(s):// URL, any fsspec URL
(s3://, gs://, ...), or a registry reference naming one of them (`registry`).

A remote checkpoint is the same directory layout (`format`) under a base URL:
`<uri>/manifest.json` lists every other file with its size and sha256. Fetching reads
the manifest first and refuses it unless it verifies (`manifest.parse_manifest`: its own
hash, and every listed name a plain file name, so a crafted manifest cannot write
outside the target directory), then streams each file into a staging directory next to
the target, checking its size and sha256 on the way, verifies the whole staged
checkpoint again from disk (`read.read_manifest`), checks it is the checkpoint meant
(`trust`), and only then renames it into place. Nothing is unpickled: the files are JSON
and safetensors.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from orncbf.checkpoints import cache
from orncbf.checkpoints.format import MANIFEST, CheckpointError
from orncbf.checkpoints.manifest import parse_manifest
from orncbf.checkpoints.read import read_manifest, resolve_checkpoint
from orncbf.checkpoints.registry import Reference, resolve_reference
from orncbf.checkpoints.source import FileSource, is_local, local_path
from orncbf.checkpoints.trust import check_identity, check_pin, check_transport

# A manifest is small JSON; a bigger one is not a checkpoint manifest.
MAX_MANIFEST_BYTES = 16 * 2**20


def pull_checkpoint(
    uri: str,
    target: str | os.PathLike[str],
    storage_options: Mapping[str, Any] | None = None,
    *,
    expected_sha256: str | None = None,
    allow_http: bool = False,
) -> Path:
    """Download the checkpoint at `uri` into the new (or empty) directory `target` and verify it
    (against `expected_sha256` and the registry entry too, where there is one)."""
    pin = check_pin(expected_sha256)
    target = Path(target)
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise CheckpointError(f"--to {str(target)!r} exists and is not an empty directory; choose a new directory")
    reference = _resolve(uri, storage_options, allow_http)
    staging = _download(reference, target, storage_options, pin)
    if target.exists():
        target.rmdir()  # empty, checked above
    os.rename(staging, target)
    return target


def fetch_checkpoint(
    uri: str,
    cache_dir: str | os.PathLike[str],
    storage_options: Mapping[str, Any] | None = None,
    *,
    expected_sha256: str | None = None,
    allow_http: bool = False,
) -> Path:
    """A verified local checkpoint directory for `uri`: the path itself if local, else a download into
    `cache_dir` (made private, `orncbf.checkpoints.cache`).

    A remote checkpoint is fetched afresh every time (the object behind a URI such as
    `.../best` changes as training goes on) into a staging directory, swapped in for the
    URI's cached copy only once verified: a failed fetch leaves the last verified copy in place.
    """
    pin = check_pin(expected_sha256)
    reference = _resolve(uri, storage_options, allow_http)
    if is_local(reference.uri):
        directory, manifest, _ = read_manifest(local_path(reference.uri))
        check_identity(manifest, str(directory), pin, reference.entry)
        return directory
    target = cache.private_directory(cache_dir) / f"checkpoint-{hashlib.sha256(uri.encode()).hexdigest()[:16]}"
    try:
        staging = _download(reference, target, storage_options, pin)
    except CheckpointError as error:
        if target.is_dir():
            raise CheckpointError(f"{error}; the last verified copy is kept at {target}") from None
        raise
    return cache.swap_in(staging, target)


def _resolve(uri: str, storage_options: Mapping[str, Any] | None, allow_http: bool) -> Reference:
    check_transport(uri, allow_http)
    return resolve_reference(uri, storage_options)  # a registry reference names one of its checkpoints


def _download(reference: Reference, target: Path, storage_options: Mapping[str, Any] | None, pin: str | None) -> Path:
    """A staging sibling of `target` holding the checkpoint, verified file by file, as a whole, and
    against the pin and the registry entry."""
    uri = str(resolve_checkpoint(local_path(reference.uri))) if is_local(reference.uri) else reference.uri
    source = FileSource(uri, storage_options)
    where = source.describe(MANIFEST)
    manifest_bytes = source.read(MANIFEST, MAX_MANIFEST_BYTES, "a checkpoint manifest")
    if manifest_bytes is None:
        raise CheckpointError(f"{where}: missing (not a checkpoint, or an incomplete one)")
    manifest = parse_manifest(manifest_bytes, where)
    target.parent.mkdir(parents=True, exist_ok=True)  # only once the manifest's names are checked
    cache.sweep(target)
    staging = cache.staging_for(target)
    staging.mkdir()
    try:
        for name, listed in manifest.files.items():
            source.copy(name, staging / name, listed.size, listed.sha256)
        (staging / MANIFEST).write_bytes(manifest_bytes)
        _, verified, _ = read_manifest(staging)  # every file once more, from disk
        check_identity(verified, where, pin, reference.entry)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return staging
