"""What a dataset store says about the robot and its observations, for training and checkpoints.

The positional patch nodes sit on cell centres (`orncbf.grid`), so the costmap
resolution is their spacing and needs no separate record; the costmap is robot-centred
with its lower-left corner (origin) at (−H·r/2, −W·r/2). The dynamics come from the
store's job spec (`schemas.datagen.JobSpec`): `dynamics` = {"name": ..., "parameters": {...}}.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from orncbf.checkpoints.records import DynamicsRecord, GeometryRecord, GridRecord, ObservationRecord
from orncbf.dynamics import ControlAffineDynamics, dynamics_name, import_refusal, make_dynamics
from orncbf.model import MainNetworkSpec
from orncbf.sdf import INTERPOLATION_MARGIN

if TYPE_CHECKING:
    from orncbf.store import DatasetReader

# The convention d̄ and the origin follow; a checkpoint carries it so a user needs no orncbf source.
OBSERVATION_CONVENTION = (
    "occupancy and SDF arrays are indexed [ix, iy] (axis 0 is x); the costmap is robot-centred, its lower-left "
    "corner (origin) at (-H*r/2, -W*r/2) m; cell (i, j) covers origin + [i, i+1) r x [j, j+1) r and its SDF value "
    "sits at the centre origin + ((i + 0.5) r, (j + 0.5) r)"
)
SDF_CONVENTION = {
    "function": "orncbf.sdf.signed_distance",
    "description": (
        "metres, positive in free space, at cell centres; centre-to-square distances (EDT) lowered by "
        "interpolation_margin_cells * r so that its bilinear interpolation is <= 0 inside every occupied cell"
    ),
    "interpolation_margin_cells": float(INTERPOLATION_MARGIN),
    "interpolation": "bilinear between cell centres, clamped outside the outermost centres (orncbf.interpolation)",
}


class DatasetGeometryError(ValueError):
    """A store whose spec or layout does not say what training needs."""


@dataclass(frozen=True)
class DatasetGeometry:
    """The robot, the costmap frame and the training patch of one store."""

    dynamics: ControlAffineDynamics
    state_names: tuple[str, ...]
    costmap_shape: tuple[int, int]
    resolution: float
    patch_coordinates: tuple[tuple[float, ...], ...]

    @classmethod
    def from_reader(cls, reader: DatasetReader, allow_dynamics_import: bool = False) -> DatasetGeometry:
        layout = reader.layout
        dynamics = store_dynamics(reader.spec, allow_dynamics_import)
        if dynamics.state_names != layout.state_names:
            raise DatasetGeometryError(
                f"the store's states {list(layout.state_names)} are not those of its dynamics "
                f"{dynamics_name(dynamics)!r} {list(dynamics.state_names)}"
            )
        return cls(
            dynamics,
            layout.state_names,
            layout.costmap_shape,
            patch_resolution(layout.patch_coordinates),
            layout.patch_coordinates,
        )

    @property
    def origin(self) -> tuple[float, float]:
        """The costmap's lower-left corner (m)."""
        return -self.costmap_shape[0] * self.resolution / 2, -self.costmap_shape[1] * self.resolution / 2

    @property
    def patch_shape(self) -> tuple[int, ...]:
        return tuple(len(c) for c in self.patch_coordinates)

    @property
    def periodic(self) -> tuple[bool, ...]:
        return tuple(d in self.dynamics.periodic_dims for d in range(len(self.state_names)))

    def patch_states(self) -> np.ndarray:
        """Every patch node as a state, (P, n) float32, in the stored value's C order."""
        mesh = np.meshgrid(*[np.asarray(c) for c in self.patch_coordinates], indexing="ij")
        return np.stack(mesh, axis=-1).reshape(-1, len(self.state_names)).astype(np.float32)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the patch per state; a periodic dim spans its whole period."""
        lower = np.array([c[0] for c in self.patch_coordinates])
        upper = np.array([c[-1] for c in self.patch_coordinates])
        for d in self.dynamics.periodic_dims:
            nodes = self.patch_coordinates[d]
            upper[d] = nodes[0] + len(nodes) * (nodes[1] - nodes[0]) if len(nodes) > 1 else nodes[0] + 2 * math.pi
        return lower, upper

    def main_network_spec(self, inputs: str = "normalised", **architecture: Any) -> MainNetworkSpec:
        """The featurisation for this patch: `normalised` (patch span ↦ [−1, 1], θ ↦ (cos, sin)) or `raw`."""
        if inputs == "raw":
            n = len(self.state_names)
            return MainNetworkSpec(n, (False,) * n, (0.0,) * n, (1.0,) * n, **architecture)
        if inputs != "normalised":
            raise DatasetGeometryError(f"model.main.inputs must be 'normalised' or 'raw', got {inputs!r}")
        lower = [c[0] for c in self.patch_coordinates]
        upper = [c[-1] if len(c) > 1 else c[0] + 1.0 for c in self.patch_coordinates]
        return MainNetworkSpec.from_spans(lower, upper, self.periodic, **architecture)

    def record(self) -> GeometryRecord:
        """As a checkpoint's manifest records it: dynamics, grid patch, observation frame, SDF convention."""
        return GeometryRecord(
            dynamics=DynamicsRecord(dynamics_name(self.dynamics), self.dynamics.parameters()),
            grid=GridRecord(self.state_names, self.periodic, self.patch_shape, self.patch_coordinates),
            observation=ObservationRecord(self.costmap_shape, self.resolution, self.origin, OBSERVATION_CONVENTION),
            sdf=SDF_CONVENTION,
        )


def store_dynamics(spec: Mapping[str, Any], allow_import: bool = False) -> ControlAffineDynamics:
    """The dynamics a store's job spec names; an import path only with `allow_import` (the server's gate)."""
    entry = spec.get("dynamics")
    if isinstance(entry, Mapping) and isinstance(entry.get("name"), str):
        refusal = import_refusal(entry["name"], allow_import, "the store's spec", "pass --allow-dynamics-import")
        if refusal is not None:
            raise DatasetGeometryError(refusal)
        return make_dynamics(entry["name"], dict(entry.get("parameters") or {}))
    raise DatasetGeometryError(
        f"the store's spec has dynamics = {entry!r}; expected {{'name': 'dubins_car', 'parameters': {{...}}}}"
    )


def patch_resolution(patch_coordinates: tuple[tuple[float, ...], ...]) -> float:
    """The costmap resolution: the spacing of the positional patch nodes (cell centres)."""
    spacings = [np.diff(np.asarray(c)) for c in patch_coordinates[:2]]
    if any(len(s) == 0 for s in spacings):
        raise DatasetGeometryError("the patch needs at least 2 nodes per positional axis to give the resolution")
    spacing = np.concatenate(spacings)
    resolution = float(spacing.mean())
    if not resolution > 0 or np.max(np.abs(spacing - resolution)) > 1e-6 * resolution:
        raise DatasetGeometryError(
            f"positional patch nodes must be evenly spaced cell centres; spacings {sorted(set(spacing.tolist()))}"
        )
    return resolution
