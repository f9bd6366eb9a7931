"""The server's settings: one validated `BaseSettings`, read from `ORNCBF_*` environment variables.

    ORNCBF_CHECKPOINT=s3://bucket/runs/best  ORNCBF_AUTH_TOKEN=...  orncbf serve

`orncbf serve` flags override the environment. Setting `ORNCBF_AUTH_TOKEN` turns on
bearer-token auth for every /v1 endpoint (health, readiness and metrics stay open for
probes and scrapers); on a host other than loopback it is required, unless
`ORNCBF_AUTH_DISABLED=true` says that an open /v1 is meant.
"""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.trust import check_pin
from schemas.serving import MAX_BATCH, MAX_STATES, UnknownCells


def default_cache_directory() -> Path:
    """$XDG_CACHE_HOME/orncbf/checkpoints, else ~/.cache/orncbf/checkpoints: the XDG base
    directory convention, read here, at the edge, like every other setting."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "orncbf" / "checkpoints"


class ServerSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="ORNCBF_", extra="ignore", frozen=True)

    checkpoint: str | None = Field(
        default=None, description="checkpoint URI: a local directory, an http(s):// URL or an fsspec URL (s3://...)"
    )
    checkpoint_cache: Path = Field(
        default_factory=default_cache_directory,
        description="where remote checkpoints are downloaded to (made private: mode 0700, this user's)",
    )
    checkpoint_sha256: str | None = Field(
        default=None, description="refuse the checkpoint unless its id (manifest sha256) is this: a pin"
    )
    allow_http: bool = Field(default=False, description="accept a plain http:// checkpoint URL (unprotected)")
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    auth_token: SecretStr | None = Field(default=None, description="if set, /v1 requires 'Authorization: Bearer <it>'")
    auth_disabled: bool = Field(
        default=False, description="serve /v1 without a token on a non-loopback host (an explicit choice)"
    )
    max_body_bytes: int | None = Field(
        default=None,
        ge=1024,
        description="a cap on every endpoint's body limit; by default each limit follows the checkpoint's grid "
        "shape (services/model_server/body_limits.py); bodies above it get 413 before they are read",
    )
    max_queue: int = Field(
        default=32, ge=0, le=4096, description="/v1 requests waiting beyond the inference threads; more get 503"
    )
    max_batch: int = Field(default=16, ge=1, le=MAX_BATCH, description="grids per /v1/weights/batch request")
    max_states: int = Field(default=4096, ge=1, le=MAX_STATES, description="states per /v1/evaluate request")
    unknown_cells: UnknownCells = Field(
        default="occupied", description="ROS cells of value -1: occupied (safe default), free, or reject the grid"
    )
    occupied_threshold: int = Field(default=50, ge=1, le=100, description="ROS cells >= this percent are occupied")
    png_threshold: float = Field(default=0.5, gt=0, le=1, description="png pixels darker than this are occupied")
    inference_threads: int = Field(default=2, ge=1, le=64, description="the one thread pool that runs CPU work")
    torch_threads: int | None = Field(default=None, ge=1, le=256, description="torch intra-op threads; None: torch's")
    allow_dynamics_import: bool = Field(
        default=False,
        description="let a checkpoint name dynamics by import path (this imports code the checkpoint names)",
    )

    @property
    def max_concurrent(self) -> int:
        """/v1 requests in progress at once: one per inference thread, plus the queue."""
        return self.inference_threads + self.max_queue

    @field_validator("auth_token", mode="before")
    @classmethod
    def _empty_token_is_none(cls, value: object) -> object:
        return None if value == "" else value

    @field_validator("checkpoint_sha256")
    @classmethod
    def _pin_is_a_checkpoint_id(cls, value: str | None) -> str | None:
        try:
            return check_pin(value, "checkpoint_sha256")
        except CheckpointError as error:
            raise ValueError(str(error)) from None

    @model_validator(mode="after")
    def _no_open_v1_beyond_loopback(self) -> ServerSettings:
        # An empty ORNCBF_AUTH_TOKEN must not fail open on an interface others can reach.
        if self.auth_token is None and not self.auth_disabled and not is_loopback(self.host):
            raise ValueError(
                f"host = {self.host!r} is reachable from other machines but ORNCBF_AUTH_TOKEN is unset or empty; "
                "set a token, listen on 127.0.0.1, or disable auth explicitly (ORNCBF_AUTH_DISABLED=true, --no-auth)"
            )
        return self


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 or localhost: an interface only this machine reaches."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a host name: it may resolve to anything
