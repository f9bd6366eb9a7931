"""Publishing: a verified checkpoint copied into a local registry folder and indexed (`registry`)."""

from __future__ import annotations

import json
import os
import shutil
import uuid
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.registry import FORMAT, INDEX, check_name, read_index


def publish(
    checkpoint: str | os.PathLike[str], registry: str | os.PathLike[str], name: str, version: str | None = None
) -> dict[str, Any]:
    """Copy a verified checkpoint into the local `registry` as `name`/`version` and index it.

    `version` defaults to the checkpoint's creation time (UTC, `YYYYmmddTHHMMSSZ`).
    Publishing the same name and version again replaces that entry.
    """
    check_name("name", name)
    directory, manifest, files = read_manifest(checkpoint)
    version = version or _version_from(manifest.created)
    check_name("version", version)
    registry = Path(registry)
    registry.mkdir(parents=True, exist_ok=True)
    target = registry / name / version
    staging = target.with_name(f".{version}.partial-{uuid.uuid4().hex[:8]}")
    staging.parent.mkdir(parents=True, exist_ok=True)
    shutil.copytree(directory, staging)
    read_manifest(staging)  # the copy verifies too
    if target.exists():
        shutil.rmtree(target)
    os.rename(staging, target)
    dataset = manifest.dataset
    entry: dict[str, Any] = {
        "name": name,
        "version": version,
        "path": f"{name}/{version}",
        "created": manifest.created,
        "dataset": {
            "store": None if dataset is None else dataset.uri,
            "spec_hash": None if dataset is None else dataset.spec_hash,
        },
        "metrics": dict(manifest.metrics),
        "manifest_sha256": manifest.manifest_sha256,
        "sha256": {file: listed.sha256 for file, listed in manifest.files.items()},
        "bytes": sum(len(data) for data in files.values()),
    }
    index: dict[str, Any] = (
        read_index(str(registry)) if (registry / INDEX).is_file() else {"format": FORMAT, "checkpoints": []}
    )
    kept = [e for e in index["checkpoints"] if (e["name"], e["version"]) != (name, version)]
    index["checkpoints"] = sorted([*kept, entry], key=lambda e: (e["name"], e["created"], e["version"]))
    temporary = registry / f".{INDEX}.{uuid.uuid4().hex[:8]}"
    temporary.write_text(json.dumps(index, indent=2, sort_keys=True) + "\n")
    os.replace(temporary, registry / INDEX)
    return entry


def _version_from(created: str) -> str:
    try:
        moment = datetime.fromisoformat(created)
    except ValueError:
        moment = datetime.now(UTC)
    return moment.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
