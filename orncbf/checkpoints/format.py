"""The on-disk format of a checkpoint: a directory of safetensors and JSON, nothing pickled.

    <checkpoint>/
        weights.safetensors          the CBFModel state dict
        manifest.json                everything needed to rebuild and use the model (`manifest`)
        training_state.safetensors   optimizer tensors (resume only; optional)
        training_state.json          epoch, learning rate, optimizer hyperparameters (resume only; optional)

The manifest lists the sha256 and size of every other file; the names it may list are
plain file names (`check_file_name`), so a crafted manifest cannot make anyone read,
hash or write outside the checkpoint directory.
"""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any

FORMAT = "orncbf.checkpoint/v1"
WEIGHTS = "weights.safetensors"
MANIFEST = "manifest.json"
TRAINING_TENSORS = "training_state.safetensors"
TRAINING_JSON = "training_state.json"
PREVIOUS_SUFFIX = ".previous"  # where a checkpoint waits while its replacement is renamed into place
FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")  # what a manifest may list: plain names only
SHA256 = re.compile(r"[0-9a-f]{64}")


class CheckpointError(ValueError):
    """A checkpoint that is missing, incomplete, altered or not an orncbf checkpoint."""


def check_file_name(name: object, where: str) -> None:
    """Refuse a manifest entry that is not a plain file name inside the checkpoint directory."""
    if not isinstance(name, str) or not FILE_NAME.fullmatch(name) or ".." in name or name == MANIFEST:
        raise CheckpointError(
            f"{where}: file name {name!r} is refused; names must be plain file names "
            "(letters, digits, '.', '_', '-'; no path separators, no '..', not the manifest itself) inside "
            "the checkpoint directory"
        )


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def canonical_json(value: Any) -> bytes:
    """The bytes the manifest's own hash is taken over: sorted keys, no whitespace."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def json_bytes(value: Any) -> bytes:
    """A JSON file as the checkpoint writes it (indented, sorted, no NaN)."""
    return (json.dumps(value, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()
