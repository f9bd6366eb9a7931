"""The served model: a verified checkpoint, the grid reader, and the work each endpoint does.

Everything CPU-bound for a request (JSON parsing and validation, decoding uploads, the
SDF, the hypernetwork under `torch.inference_mode()`, the runtime's h and ∇h, and the
response's JSON) runs as one job on the service's single thread pool (`run`), so the
event loop only moves bytes. Responses are serialised by pydantic-core (Rust): a
100×100 payload is ~0.3 MB of floats, ~7× faster than the standard library's encoder.
"""

from __future__ import annotations

import asyncio
import functools
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import numpy as np
import torch
from pydantic import TypeAdapter, ValidationError

from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.load import Checkpoint
from orncbf.checkpoints.manifest import CheckpointManifest
from orncbf.checkpoints.records import DynamicsRecord
from orncbf.dynamics import ControlAffineDynamics, import_refusal, make_dynamics
from orncbf.runtime import FORMAT as PAYLOAD_FORMAT
from orncbf.runtime import MainNetwork, PayloadError
from orncbf.sdf import signed_distance
from schemas.serving import (
    CheckpointInfo,
    DynamicsInfo,
    EvaluateRequest,
    GridInput,
    GridPolicy,
    Limits,
    ModelInfo,
    ObservationInfo,
    WeightsBatchRequest,
)
from services.model_server.body_limits import body_limits
from services.model_server.errors import ApiError
from services.model_server.finite import check_payload, check_values, strict_json
from services.model_server.grids import GridReader, Observation, refuse_rosbridge_envelope
from services.model_server.metrics import Metrics
from services.model_server.settings import ServerSettings

T = TypeVar("T")
GRID = TypeAdapter(GridInput)
BATCH = TypeAdapter(WeightsBatchRequest)
EVALUATE = TypeAdapter(EvaluateRequest)


def checkpoint_dynamics(record: DynamicsRecord, allow_import: bool) -> ControlAffineDynamics:
    """The manifest's dynamics; a name that is an import path is refused unless `allow_import`."""
    refusal = import_refusal(record.name, allow_import, "the checkpoint", "set ORNCBF_ALLOW_DYNAMICS_IMPORT=true")
    if refusal is not None:
        raise CheckpointError(refusal)
    return make_dynamics(record.name, dict(record.parameters))


class ModelService:
    def __init__(self, checkpoint: Checkpoint, settings: ServerSettings, metrics: Metrics) -> None:
        manifest = checkpoint.manifest
        self.checkpoint = checkpoint
        self.model = checkpoint.model.eval()
        self.settings = settings
        self.metrics = metrics
        self.dynamics = checkpoint_dynamics(manifest.geometry.dynamics, settings.allow_dynamics_import)
        self.state_names = self.dynamics.state_names
        if len(self.state_names) != self.model.config.main.state_dim:
            raise CheckpointError(
                f"the checkpoint's dynamics have states {list(self.state_names)} but its model takes "
                f"{self.model.config.main.state_dim} states"
            )
        observation = manifest.geometry.observation
        self.shape, self.resolution, self.origin = observation.shape, observation.resolution, observation.origin
        self.margin = manifest.margin  # None: never calibrated, δ = 0
        self.delta = manifest.delta
        self.checkpoint_id = manifest.manifest_sha256
        self.reader = GridReader(
            self.shape, self.resolution, settings.occupied_threshold, settings.unknown_cells, settings.png_threshold
        )
        self.body_limits = body_limits(
            self.shape, len(self.state_names), settings.max_batch, settings.max_states, settings.max_body_bytes
        )
        self.info = self._describe(manifest)
        metrics.model.info(
            {"checkpoint": self.checkpoint_id, "variant": self.info.variant, "dynamics": self.info.dynamics.name}
        )
        if settings.torch_threads is not None:
            torch.set_num_threads(settings.torch_threads)
        self.executor = ThreadPoolExecutor(settings.inference_threads, thread_name_prefix="orncbf-inference")
        self._warm_up()

    def _warm_up(self) -> None:
        """One empty grid through the whole path: a checkpoint whose (finite) weights still emit a
        non-finite network, or h, is refused before anything is served."""
        try:
            empty = Observation(np.zeros(self.shape, dtype=bool), "robot", (0.0, 0.0), "warmup")
            payload = self.payload(empty, record=False)
            h, gradient = MainNetwork.from_payload(payload).value_and_gradient(np.zeros((1, len(self.state_names))))
            check_values(h, gradient)
        except (ApiError, PayloadError) as error:
            raise CheckpointError(
                f"{self.checkpoint.path}: refused at warm-up, {error} (non-finite output for an empty grid: "
                "the run that wrote it diverged)"
            ) from None

    def _describe(self, manifest: CheckpointManifest) -> ModelInfo:
        """`GET /v1/model`: what is served, under which grid policy and limits."""
        settings = self.settings
        return ModelInfo(
            checkpoint=CheckpointInfo(
                id=self.checkpoint_id,
                format=manifest.format,
                created=manifest.created,
                epoch=manifest.epoch,
                untrained=manifest.untrained,
                metrics=dict(manifest.metrics),
                package_versions=dict(manifest.package_versions),
            ),
            variant=self.model.config.variant,
            margin=self.margin,
            dynamics=DynamicsInfo(
                name=manifest.geometry.dynamics.name,
                parameters=self.dynamics.parameters(),
                state_names=list(self.state_names),
                control_names=list(getattr(self.dynamics, "control_names", ())),
            ),
            observation=ObservationInfo(
                shape=list(self.shape),
                resolution=self.resolution,
                origin=list(self.origin),
                convention=manifest.geometry.observation.convention,
            ),
            payload_format=PAYLOAD_FORMAT,
            grid_policy=GridPolicy(
                occupied_threshold=settings.occupied_threshold,
                unknown_cells=settings.unknown_cells,
                png_threshold=settings.png_threshold,
            ),
            limits=Limits(
                max_body_bytes=max(self.body_limits.values()),
                body_bytes=self.body_limits,
                max_concurrent=settings.max_concurrent,
                max_batch=settings.max_batch,
                max_states=settings.max_states,
            ),
        )

    async def run(self, work: Callable[..., T], *args: Any) -> T:
        """`work(*args)` on the service's thread pool."""
        return await asyncio.get_running_loop().run_in_executor(self.executor, functools.partial(work, *args))

    def close(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)

    # --- the model ------------------------------------------------------------------------

    def payload(self, observation: Observation, endpoint: str = "weights", record: bool = True) -> dict[str, Any]:
        """The runtime payload of one observation, in the observation's frame."""
        sdf = signed_distance(observation.occupancy, self.resolution)
        began = time.perf_counter()
        with torch.inference_mode():
            payload = self.model.to_payload(sdf, self.origin, self.resolution, self.state_names, self.delta)
        if record:
            self.metrics.inference.labels(endpoint).observe(time.perf_counter() - began)
            self.metrics.grids.labels(observation.source).inc()
        cx, cy = observation.centre
        if cx or cy:  # featurise (x − offset)·scale at x_frame = x_robot + c: shift the offsets by c
            payload["input"]["offset"][0] += cx
            payload["input"]["offset"][1] += cy
            payload["sdf"]["origin"] = [self.origin[0] + cx, self.origin[1] + cy]
        payload["checkpoint"] = self.checkpoint_id
        payload["frame"] = {"frame_id": observation.frame_id, "grid_centre": [cx, cy]}
        check_payload(payload)
        return payload

    # --- endpoint work (runs on the pool) ------------------------------------------------

    def weights_json(self, body: bytes, resolution: float | None) -> bytes:
        if resolution is not None:
            raise ApiError(
                422,
                "invalid_request",
                "the resolution query parameter is for .npy/.png uploads; a JSON grid carries its own",
                field="resolution",
                expected="no resolution query parameter with a JSON body",
            )
        try:
            grid = GRID.validate_json(body)
        except ValidationError:
            refuse_rosbridge_envelope(body, lambda request: request)
            raise
        return strict_json(self.payload(self.reader.from_request(grid)))

    def weights_upload(self, kind: str, data: bytes, resolution: float | None) -> bytes:
        return strict_json(self.payload(self.reader.from_upload(kind, data, resolution)))

    def weights_batch(self, body: bytes) -> bytes:
        request = BATCH.validate_json(body)
        refuse_over_limit("grids", len(request.grids), self.settings.max_batch, "ORNCBF_MAX_BATCH", "answers")
        observations = [self.reader.from_request(grid, f"grids[{k}].") for k, grid in enumerate(request.grids)]
        items = [self.payload(observation, "weights_batch") for observation in observations]
        return strict_json({"items": items})

    def evaluate(self, body: bytes) -> bytes:
        try:
            request = EVALUATE.validate_json(body)
        except ValidationError:
            refuse_rosbridge_envelope(body, lambda request: request.get("grid"), "grid.")
            raise
        n = len(self.state_names)
        refuse_over_limit("states", len(request.states), self.settings.max_states, "ORNCBF_MAX_STATES", "evaluates")
        for k, state in enumerate(request.states):
            if len(state) != n:
                raise ApiError(
                    422,
                    "invalid_states",
                    f"states[{k}] has {len(state)} entries; this checkpoint's states are {list(self.state_names)}",
                    field=f"states[{k}]",
                    expected=f"{n} numbers per state ({', '.join(self.state_names)})",
                )
        observation = self.reader.from_request(request.grid, "grid.")
        payload = self.payload(observation, "evaluate")
        states = np.asarray(request.states)
        h, gradient = MainNetwork.from_payload(payload).value_and_gradient(states)
        check_values(h, gradient)
        return strict_json(
            {
                "checkpoint": self.checkpoint_id,
                "state_names": list(self.state_names),
                "frame": payload["frame"],
                "h": h.tolist(),
                "gradient": gradient.tolist(),
                "outside_window": self.outside_window(states, observation.centre),
            }
        )

    def outside_window(self, states: np.ndarray, centre: tuple[float, float]) -> list[int]:
        """Indices of the states whose (px, py) is outside the observed grid (in the response's frame)."""
        half = np.array([self.shape[0] * self.resolution / 2, self.shape[1] * self.resolution / 2])
        offset = np.abs(states[:, :2] - np.asarray(centre))
        return np.flatnonzero((offset > half).any(axis=1)).tolist()


def refuse_over_limit(field: str, count: int, limit: int, setting: str, verb: str) -> None:
    """A request list longer than the server's limit (a setting) is a 422 naming the field and the limit."""
    if count > limit:
        raise ApiError(
            422,
            "invalid_request",
            f"{field} holds {count} {field}; this server {verb} at most {limit}",
            field=field,
            expected=f"1 to {limit} {field} ({setting})",
        )
