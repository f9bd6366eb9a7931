"""Files under a base URI, read with a size cap: a local directory, an http(s):// URL or any
fsspec URL (s3://, gs://, ...). Checkpoint fetches and registry indexes both read through it.

HTTP(S) and cloud URLs go through fsspec (aiohttp for http, s3fs for s3); credentials
and endpoints come from the usual environment (`AWS_ENDPOINT_URL`, `AWS_ACCESS_KEY_ID`,
...) or `storage_options`. Nothing read is trusted by size: every read stops one byte past
what the caller allows, so a hostile server cannot fill the disk or the memory.
"""

from __future__ import annotations

import hashlib
import os
import socket
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from orncbf.checkpoints.format import CheckpointError
from orncbf.redaction import redact

CHUNK_BYTES = 2**20


def is_local(uri: str) -> bool:
    """A filesystem path (or file:// URL) rather than a remote URL."""
    return "://" not in uri or uri.startswith("file://")


def local_path(uri: str) -> Path:
    return Path(uri.removeprefix("file://")).expanduser()


def network_failure(error: BaseException) -> str | None:
    """What failed, where `error` (or what caused it) is a connection failure rather than a missing file:
    fsspec's HTTP filesystem reports a refused connection as FileNotFoundError."""
    seen: BaseException | None = error
    for _ in range(8):
        if seen is None:
            return None
        name = type(seen).__name__
        if isinstance(seen, ConnectionError | TimeoutError | socket.gaierror) or "Connect" in name:
            return f"{name}: {seen}"
        seen = seen.__cause__ or seen.__context__
    return None


class FileSource:
    """The files under `uri`: a local directory or an fsspec filesystem."""

    def __init__(self, uri: str, storage_options: Mapping[str, Any] | None = None) -> None:
        self.uri = uri.rstrip("/")
        if is_local(uri):
            self.filesystem: Any = None
            self.open_options: dict[str, Any] = {}
            self.base = str(local_path(self.uri))
            return
        import fsspec

        try:
            self.filesystem, self.base = fsspec.core.url_to_fs(self.uri, **dict(storage_options or {}))
        except (ValueError, ImportError) as error:
            raise CheckpointError(f"cannot open {redact(uri)!r} ({error}); expected a path or an fsspec URL") from None
        self.base = self.base.rstrip("/")
        # Plain HTTP servers (python -m http.server, a CI artifact host) need not support
        # range requests; stream the files instead (fsspec's block_size=0).
        self.open_options = {"block_size": 0} if uri.startswith(("http://", "https://")) else {}

    def describe(self, name: str) -> str:
        return redact(f"{self.uri}/{name}")

    def read(self, name: str, limit: int, what: str) -> bytes | None:
        """The bytes of `name` (`what` it should be, for the message), or None where there is no
        such file; refused if larger than `limit`."""
        handle = self._open(name, missing_ok=True)
        if handle is None:
            return None
        data = bytearray()
        with handle:
            while len(data) <= limit:
                chunk = _read_chunk(handle, min(CHUNK_BYTES, limit + 1 - len(data)), self.describe(name))
                if not chunk:
                    break
                data += chunk
        if len(data) > limit:
            raise CheckpointError(f"{self.describe(name)}: larger than {limit} bytes; not {what}")
        return bytes(data)

    def copy(self, name: str, destination: Path, size: int, digest: str) -> None:
        """`name` into `destination` (synced), refused unless it has exactly `size` bytes of sha256 `digest`."""
        where = self.describe(name)
        hasher = hashlib.sha256()
        written = 0
        with self._open(name) as handle, open(destination, "wb") as out:
            while True:
                chunk = _read_chunk(handle, min(CHUNK_BYTES, size + 1 - written), where)
                if not chunk:
                    break
                written += len(chunk)
                if written > size:
                    raise CheckpointError(f"{where}: longer than the {size} bytes the manifest lists (altered)")
                hasher.update(chunk)
                out.write(chunk)
            out.flush()
            os.fsync(out.fileno())
        if written != size:
            raise CheckpointError(f"{where}: {written} bytes, the manifest lists {size} (truncated)")
        if hasher.hexdigest() != digest:
            raise CheckpointError(f"{where}: sha256 does not match the manifest (altered)")

    def _open(self, name: str, missing_ok: bool = False) -> Any:
        where = self.describe(name)
        try:
            if self.filesystem is None:
                return open(os.path.join(self.base, name), "rb")  # closed by the caller
            return self.filesystem.open(f"{self.base}/{name}", "rb", **self.open_options)
        except OSError as error:
            if failure := network_failure(error):
                raise CheckpointError(f"{where}: cannot connect ({redact(failure)}); a network error") from None
            if isinstance(error, FileNotFoundError):
                if missing_ok:
                    return None
                raise CheckpointError(f"{where}: missing (not a checkpoint, or an incomplete one)") from None
            raise CheckpointError(f"{where}: cannot be read ({redact(str(error))})") from None


def _read_chunk(handle: Any, size: int, where: str) -> bytes:
    if size <= 0:
        return b""
    try:
        return handle.read(size)
    except OSError as error:
        raise CheckpointError(f"{where}: read failed ({error})") from None
