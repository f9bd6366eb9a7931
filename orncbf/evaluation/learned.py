"""ORN-CBF and ON-CBF in the loop: on each observation, d̄ → hypernetwork → main-network
payload → numpy runtime; every tick, the runtime's CBF-QP (paper Fig. 2).

Where the payload comes from is a `PayloadSource`: the checkpoint's model in this
process (`ModelPayloads`, torch) or the model server over HTTP (`orncbf.evaluation.remote`).
Both hand the runtime the same JSON-able payload, so the filter downstream of it is
the same code either way. A `LearnedSource` says which: a checkpoint directory, or a
server's URL with its bearer token.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

from orncbf.dynamics import ControlAffineDynamics
from orncbf.evaluation.robot_centred import RobotCentredFilter
from orncbf.runtime import MainNetwork, SafetyFilter
from orncbf.sdf import signed_distance
from orncbf.sim import Observation

if TYPE_CHECKING:
    from schemas.evaluation import EvaluationSpec


@dataclass(frozen=True)
class LearnedSource:
    """Where a learned filter's payloads come from: a checkpoint directory loaded in this
    process, or the base URL of a model server serving one (`server=True`, with the server's
    bearer `token` where it wants one; the command line reads it from the environment)."""

    uri: str
    server: bool = False
    token: str | None = field(default=None, repr=False)


def learned_margin(spec: EvaluationSpec, manifest: Mapping[str, Any]) -> float:
    """The δ a learned filter subtracts from h: the spec's `margin` (`orncbf evaluate --margin`)
    where set, else the checkpoint's calibrated one (0 where it has none)."""
    from schemas.margin import margin_delta

    return spec.margin if spec.margin is not None else margin_delta(manifest)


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
