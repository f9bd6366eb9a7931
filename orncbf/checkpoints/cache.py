"""The directory remote checkpoints are downloaded to: private to this user, one folder per URI.

A predictable, shared path (`/tmp/orncbf-checkpoints`) lets another local user plant or
swap a checkpoint before the server loads it. The cache is therefore a directory this user
owns with mode 0700: created so, tightened if it is ours but open, or, where the given
directory belongs to someone else (a world-writable volume), a private `orncbf-<uid>`
folder inside it. A symbolic link is refused in either place.

A fetch downloads into a staging sibling and swaps it in only once verified
(`swap_in`), so the last verified copy survives a failed fetch; staging left by a killed
fetch is swept first (`sweep`).

Which directory is the caller's to say (`fetch_checkpoint(uri, cache_dir)`): the library
reads no environment. The server resolves its default at its edge, in its settings
(`services.model_server.settings`: `ORNCBF_CHECKPOINT_CACHE`, else the XDG cache home).
"""

from __future__ import annotations

import os
import shutil
import stat
import uuid
from pathlib import Path

from orncbf.checkpoints.format import CheckpointError

STAGING_MARK = ".partial-"
RETIRED_MARK = ".retired-"


def private_directory(path: str | os.PathLike[str]) -> Path:
    """`path` (or a private folder inside it) as a directory of this user with mode 0700."""
    path = Path(path).expanduser()
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as error:
        raise CheckpointError(
            f"checkpoint cache {str(path)!r} cannot be created ({error}); set ORNCBF_CHECKPOINT_CACHE to a "
            "directory of your own"
        ) from None
    info = os.lstat(path)
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        raise CheckpointError(f"checkpoint cache {str(path)!r} is a symbolic link or not a directory; refused")
    if info.st_uid != os.getuid():
        return private_directory(path / f"orncbf-{os.getuid()}")
    if stat.S_IMODE(info.st_mode) & 0o077:
        os.chmod(path, 0o700)
    return path


def sweep(target: Path) -> None:
    """Remove what killed fetches of `target` left behind (full-size staging copies)."""
    for mark in (STAGING_MARK, RETIRED_MARK):
        for stale in target.parent.glob(f".{target.name}{mark}*"):
            shutil.rmtree(stale, ignore_errors=True)


def staging_for(target: Path) -> Path:
    return target.with_name(f".{target.name}{STAGING_MARK}{uuid.uuid4().hex[:8]}")


def swap_in(staging: Path, target: Path) -> Path:
    """Put the verified `staging` where `target` is, retiring the old copy only after the rename."""
    retired = target.with_name(f".{target.name}{RETIRED_MARK}{uuid.uuid4().hex[:8]}")
    if target.exists():
        os.rename(target, retired)
    os.rename(staging, target)
    shutil.rmtree(retired, ignore_errors=True)
    return target
