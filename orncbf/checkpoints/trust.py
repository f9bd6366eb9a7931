"""Whether a fetched checkpoint is the one that was meant: the transport, a pin, the registry's record.

`manifest_sha256` hashes the manifest, and the manifest lists the sha256 of every other
file, so the id names the whole checkpoint; but whoever can write the files can rewrite
weights and manifest together and the pair still verifies. What fixes the identity is a
record kept elsewhere: a pin given by the user (`--checkpoint-sha256`,
`ORNCBF_CHECKPOINT_SHA256`, `orncbf checkpoints pull --sha256`, or a registry reference
`REGISTRY#name@sha256:<id>`), or the registry entry's hashes, compared after the download
is verified and before it is used. Plain http:// can be rewritten in transit, so it is
refused unless the caller opts in.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from orncbf.checkpoints.format import SHA256, CheckpointError

if TYPE_CHECKING:
    from orncbf.checkpoints.manifest import CheckpointManifest

PIN_PREFIX = "sha256:"


def check_pin(value: str | None, field: str = "expected_sha256") -> str | None:
    """`value` (with or without the `sha256:` prefix) as 64 lowercase hex digits, or None."""
    if value is None:
        return None
    digest = value.removeprefix(PIN_PREFIX)
    if not SHA256.fullmatch(digest):
        raise CheckpointError(
            f"{field} = {value!r:.80} must be 64 lowercase hex digits (a checkpoint id, as /readyz and "
            "`orncbf checkpoints pull` show it), optionally prefixed 'sha256:'"
        )
    return digest


def check_transport(uri: str, allow_http: bool) -> None:
    """Refuse plain http:// unless `allow_http`: nothing protects the bytes in transit."""
    if uri.lower().startswith("http://") and not allow_http:
        raise CheckpointError(
            f"{uri.split('://', 1)[0]}://...: plain http:// is refused for checkpoints (anyone on the path can "
            "swap the weights and their manifest together); use https:// or s3://, pin the checkpoint, or opt "
            "in with --allow-http (ORNCBF_ALLOW_HTTP=true, allow_http=True)"
        )


def check_identity(
    manifest: CheckpointManifest, where: str, pin: str | None = None, entry: Mapping[str, Any] | None = None
) -> None:
    """Refuse a verified manifest that is not the pinned checkpoint or not the registry entry's."""
    actual = manifest.manifest_sha256
    if pin is not None and actual != pin:
        raise CheckpointError(
            f"{where}: is checkpoint {str(actual)[:12]}..., not the pinned sha256:{pin[:12]}... "
            "(the files changed, or the pin names another checkpoint)"
        )
    if entry is None:
        return
    label = f"registry entry {entry.get('name')}@{entry.get('version')}"
    recorded = entry.get("sha256")
    listed = {name: f.sha256 for name, f in manifest.files.items()}
    if entry.get("manifest_sha256") != actual or (isinstance(recorded, Mapping) and dict(recorded) != listed):
        raise CheckpointError(
            f"{where}: does not match the {label} (the registry recorded checkpoint "
            f"{str(entry.get('manifest_sha256'))[:12]}..., the files are {str(actual)[:12]}...); "
            "they were replaced after publishing"
        )
