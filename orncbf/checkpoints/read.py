"""Reading a checkpoint directory: the manifest verified, then every file it lists.

`read_manifest` re-hashes the bytes it returns, so a file changed, truncated or missing
is refused with a `CheckpointError` before anything is parsed from it. A reader finding
only `<name>.previous` (a writer crashed between its two renames, `write`) takes it: it
is complete by construction.
"""

from __future__ import annotations

import os
from pathlib import Path

from orncbf.checkpoints.format import MANIFEST, PREVIOUS_SUFFIX, CheckpointError, sha256
from orncbf.checkpoints.manifest import CheckpointManifest, parse_manifest


def resolve_checkpoint(path: str | os.PathLike[str]) -> Path:
    """`path`, or its `.previous` copy where a crash left only that."""
    path = Path(path)
    if path.is_dir():
        return path
    previous = path.with_name(path.name + PREVIOUS_SUFFIX)
    if previous.is_dir():
        return previous
    raise CheckpointError(f"no checkpoint directory at {str(path)!r}")


def read_manifest(path: str | os.PathLike[str]) -> tuple[Path, CheckpointManifest, dict[str, bytes]]:
    """(directory, manifest, verified file bytes) of the checkpoint at `path`."""
    directory = resolve_checkpoint(path)
    manifest = parse_manifest(_read(directory / MANIFEST), str(directory / MANIFEST))
    verified = {}
    for name, listed in manifest.files.items():
        data = _read(directory / name)
        if len(data) != listed.size:
            raise CheckpointError(
                f"{directory / name}: {len(data)} bytes, the manifest says {listed.size} (truncated or altered)"
            )
        if sha256(data) != listed.sha256:
            raise CheckpointError(f"{directory / name}: sha256 does not match the manifest (altered)")
        verified[name] = data
    return directory, manifest, verified


def _read(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(f"{path}: missing (the checkpoint is incomplete)") from None
