"""ORN-CBF and ON-CBF in the loop: on each observation, d̄ → hypernetwork → main-network
payload → numpy runtime; every tick, the runtime's CBF-QP (paper Fig. 2).

Where the payload comes from is a `PayloadSource`: the checkpoint's model in this
process (`ModelPayloads`, torch) or the model server over HTTP (`orncbf.evaluation.remote`).
Both hand the runtime the same JSON-able payload, so the filter downstream of it is
the same code either way. A `LearnedSource` says which: a checkpoint directory, or a
server's URL with its bearer token; a `LearnedModel` is what the evaluation knows of it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from orncbf.checkpoints.margin import SafetyMargin, manifest_margin
from orncbf.checkpoints.records import DynamicsRecord, ObservationRecord
from orncbf.dynamics import ControlAffineDynamics
from orncbf.evaluation.robot_centred import RobotCentredFilter
from orncbf.runtime import MainNetwork, SafetyFilter
from orncbf.sdf import signed_distance
from orncbf.sim import Observation

if TYPE_CHECKING:
    from orncbf.checkpoints.manifest import CheckpointManifest
    from schemas.evaluation import EvaluationSpec


@dataclass(frozen=True)
class LearnedSource:
    """Where a learned filter's payloads come from: a checkpoint directory loaded in this
    process, or the base URL of a model server serving one (`server=True`, with the server's
    bearer `token` where it wants one; the command line reads it from the environment)."""

    uri: str
    server: bool = False
    token: str | None = field(default=None, repr=False)


@dataclass(frozen=True)
class LearnedModel:
    """What the evaluation needs to know of a learned model, from a checkpoint's verified
    manifest (no tensors are loaded) or from a model server's /v1/model."""

    variant: str
    dynamics: DynamicsRecord
    observation: ObservationRecord
    margin: SafetyMargin | None  # the calibrated δ (None: 0); a server's is the one it applies
    patch_shape: tuple[int, ...] | None = None  # the training patch (a checkpoint's; a server does not say)

    @classmethod
    def from_manifest(cls, manifest: CheckpointManifest) -> LearnedModel:
        geometry = manifest.geometry
        patch_shape = geometry.grid.patch_shape
        return cls(manifest.variant, geometry.dynamics, geometry.observation, manifest.margin, patch_shape)

    @classmethod
    def from_model_info(cls, info: Mapping[str, Any]) -> LearnedModel:
        """From the JSON of the server's `GET /v1/model` (`schemas.serving.ModelInfo`)."""
        dynamics = DynamicsRecord.from_dict(info.get("dynamics"))
        observation = ObservationRecord.from_dict(info.get("observation"))
        return cls(str(info.get("variant")), dynamics, observation, manifest_margin(info))


def learned_margin(spec: EvaluationSpec, model: LearnedModel) -> float:
    """The δ a learned filter subtracts from h: the spec's `margin` (`orncbf evaluate --margin`)
    where set, else the checkpoint's calibrated one (0 where it has none)."""
    if spec.margin is not None:
        return spec.margin
    return 0.0 if model.margin is None else model.margin.delta


class PayloadSource(Protocol):
    """The main network of one observation (in its robot-centred frame), as the runtime consumes it."""

    def __call__(self, observation: Observation, state_names: Sequence[str]) -> Mapping[str, Any]: ...


class ModelPayloads:
    """Payloads from a `CBFModel` held in this process: d̄ = signed_distance(o), one hypernetwork pass;
    `margin` is the δ the runtime subtracts from h (the checkpoint's, as the server sends it)."""

    def __init__(self, model: Any, margin: float = 0.0) -> None:
        self.model = model.eval()
        self.variant = model.config.variant
        self.margin = float(margin)

    def __call__(self, observation: Observation, state_names: Sequence[str]) -> Mapping[str, Any]:
        import torch

        sdf = signed_distance(observation.occupancy, observation.resolution)
        with torch.inference_mode():
            return self.model.to_payload(sdf, observation.origin, observation.resolution, state_names, self.margin)


class LearnedCBF(RobotCentredFilter):
    """A hypernetwork-conditioned CBF (orn or on) behind the runtime's `SafetyFilter`, α(h) = k·h."""

    def __init__(self, name: str, dynamics: ControlAffineDynamics, payloads: PayloadSource, alpha: float) -> None:
        super().__init__()
        self.name = name
        self.dynamics = dynamics
        self.payloads = payloads
        self.alpha = float(alpha)

    def observe(self, observation: Observation) -> None:
        payload = self.payloads(observation, self.dynamics.state_names)
        self.use(SafetyFilter(self.dynamics, MainNetwork.from_payload(payload), alpha=self.alpha), observation)
