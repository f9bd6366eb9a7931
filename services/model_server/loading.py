"""Loading the checkpoint: fetched (local, http(s), fsspec), hash-verified, then served.

`orncbf serve` loads before it starts listening, so a bad checkpoint is a one-line error
and exit code 2. An app created without a service (`uvicorn --factory
services.model_server.main:create_app`, configured by the environment) loads in the
background: /healthz answers at once, /readyz and /v1 answer 503 until the model is in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from orncbf.checkpoints.fetch import fetch_checkpoint
from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.source import network_failure
from services.model_server.metrics import Metrics
from services.model_server.service import ModelService
from services.model_server.settings import ServerSettings


def load_service(settings: ServerSettings, metrics: Metrics) -> ModelService:
    if not settings.checkpoint:
        raise CheckpointError("no checkpoint given: pass --checkpoint URI or set ORNCBF_CHECKPOINT")
    directory = fetch_checkpoint(
        settings.checkpoint,
        settings.checkpoint_cache,
        expected_sha256=settings.checkpoint_sha256,
        allow_http=settings.allow_http,
    )
    return ModelService(load_checkpoint(directory), settings, metrics)


def failure_code(error: BaseException) -> str:
    """A short, secret-free reason for /readyz: checkpoint_unreachable, checkpoint_invalid or load_failed."""
    if network_failure(error) or "cannot connect" in str(error):
        return "checkpoint_unreachable"
    return "checkpoint_invalid" if isinstance(error, CheckpointError) else "load_failed"


@dataclass
class ModelSlot:
    """The app's model: loading, ready (with its service) or failed (with a short code; the log has the detail)."""

    status: Literal["loading", "ready", "failed"] = "loading"
    service: ModelService | None = None
    detail: str | None = None

    def ready(self, service: ModelService) -> None:
        self.status, self.service, self.detail = "ready", service, None

    def failed(self, reason: str) -> None:
        self.status, self.service, self.detail = "failed", None, reason
