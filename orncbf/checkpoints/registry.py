"""A checkpoint registry: a folder (or a URL serving it) with `index.json` and one
checkpoint directory per published version (`publish`).

    <registry>/
        index.json                       {"format": "orncbf.registry/v1", "checkpoints": [entry, ...]}
        <name>/<version>/manifest.json   a checkpoint directory, verbatim
        <name>/<version>/weights.safetensors ...

Each entry lists `name`, `version`, `path` (relative to the registry), `created`,
`dataset` (store URI and spec hash), `metrics` (the checkpoint's), `manifest_sha256`
and the `sha256` of every file. A URI may name a registry instead of a checkpoint:

    <registry>                 the newest entry
    <registry>#<name>          the newest version of <name>
    <registry>#<name>@<version>
    <registry>#<name>@sha256:<id>  the entry of that checkpoint id (a pin)

`resolve_reference` turns such a URI into the checkpoint's own URI (a local path or any
URL `source` reads: https://, s3://) and the entry, whose hashes the fetch compares with
what it downloads (`resolve_checkpoint_uri`: the URI alone), so `orncbf serve --checkpoint`
and `orncbf checkpoints pull` take registries as they are. CI publishes to
`artifacts/checkpoints/` (see `.ci/run`).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.source import FileSource
from orncbf.checkpoints.trust import PIN_PREFIX, check_pin
from orncbf.redaction import redact

FORMAT = "orncbf.registry/v1"
INDEX = "index.json"
MAX_INDEX_BYTES = 16 * 2**20
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")


class RegistryError(CheckpointError):
    """A registry index or reference that cannot be used."""


def read_index(registry: str, storage_options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The validated index of the registry at `registry` (a path or URL)."""
    where = redact(f"{registry.rstrip('/')}/{INDEX}")
    data = _index_bytes(registry, storage_options)
    if data is None:
        raise RegistryError(f"{where}: missing; {redact(registry)!r} is not a checkpoint registry")
    try:
        index = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise RegistryError(f"{where}: not valid JSON ({error})") from None
    if not isinstance(index, dict) or index.get("format") != FORMAT or not isinstance(index.get("checkpoints"), list):
        raise RegistryError(f"{where}: expected {{'format': {FORMAT!r}, 'checkpoints': [...]}}")
    for entry in index["checkpoints"]:
        if not isinstance(entry, dict) or not all(isinstance(entry.get(k), str) for k in ("name", "version", "path")):
            raise RegistryError(f"{where}: every entry needs string 'name', 'version' and 'path'")
        if entry["path"] != f"{entry['name']}/{entry['version']}":
            raise RegistryError(f"{where}: entry path {entry['path']!r} must be '<name>/<version>'")
        check_name("name", entry["name"], where)
        check_name("version", entry["version"], where)
    return index


@dataclass(frozen=True)
class Reference:
    """What a URI names: the checkpoint's own URI, and the registry entry it was resolved through
    (whose hashes the fetched checkpoint must match), or None for a plain checkpoint URI."""

    uri: str
    entry: dict[str, Any] | None = None


def resolve_reference(uri: str, storage_options: Mapping[str, Any] | None = None) -> Reference:
    """The checkpoint that `uri` names: itself, or a registry entry (see the module docstring);
    `#name@sha256:<id>` picks the entry of that checkpoint id."""
    base, _, reference = uri.partition("#")
    if not reference and _index_bytes(base, storage_options) is None:
        return Reference(uri)  # a checkpoint, not a registry
    index = read_index(base, storage_options)
    name, _, version = reference.partition("@")
    candidates = [e for e in index["checkpoints"] if (not name or e["name"] == name)]
    if version.startswith(PIN_PREFIX):
        pin = check_pin(version, f"{redact(uri)!r}: the pin")
        candidates = [e for e in candidates if e.get("manifest_sha256") == pin]
    elif version:
        candidates = [e for e in candidates if e["version"] == version]
    if not candidates:
        listed = sorted({f"{e['name']}@{e['version']}" for e in index["checkpoints"]})
        raise RegistryError(
            f"{redact(uri)!r}: no checkpoint {reference or '(newest)'!r} in the registry; it has {listed}"
        )
    newest = max(candidates, key=lambda e: (str(e.get("created", "")), e["version"]))
    return Reference(f"{base.rstrip('/')}/{newest['path']}", newest)


def resolve_checkpoint_uri(uri: str, storage_options: Mapping[str, Any] | None = None) -> str:
    """The checkpoint URI that `uri` names (`resolve_reference(...).uri`)."""
    return resolve_reference(uri, storage_options).uri


def check_name(field: str, value: str, where: str = "registry") -> None:
    if not isinstance(value, str) or not _NAME.fullmatch(value) or ".." in value:
        raise RegistryError(
            f"{where}: {field} {value!r} must be 1-128 letters, digits, '.', '_' or '-' (no '/', no '..')"
        )


def _index_bytes(registry: str, storage_options: Mapping[str, Any] | None) -> bytes | None:
    """The registry's index.json, or None where there is none."""
    return FileSource(registry, storage_options).read(INDEX, MAX_INDEX_BYTES, "a registry index")
