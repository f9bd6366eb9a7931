"""An untrained checkpoint: a freshly initialised `CBFModel` written through the checkpoint API.

Its manifest has the same dynamics, grid, observation and SDF records a trained one
has (`DatasetGeometry.record`), so everything downstream of training (the model
server, the client, the runtime) can be built, tested and benchmarked before a model
is trained. Its h is meaningless as a safety certificate; `manifest.untrained` says so.
It lives under tests/ (the benches import it from here): the library's checkpoint code does
not depend on the trainer's `DatasetGeometry`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from orncbf.checkpoints.manifest import TrainingRecord
from orncbf.checkpoints.write import write_checkpoint
from orncbf.dynamics import make_dynamics
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.model import CBFModel, HyperNetworkConfig, ModelConfig, Variant
from orncbf.training.geometry import DatasetGeometry

# Nodes per non-positional state dim of the notional training grid: only its span matters
# (it sets the featurisation's offset and scale).
OTHER_DIM_NODES = 9


def untrained_geometry(
    dynamics: str = "dubins_car",
    parameters: dict[str, Any] | None = None,
    costmap_shape: tuple[int, int] = (100, 100),
    resolution: float = 0.06,
    patch: tuple[int, int] = (16, 16),
) -> DatasetGeometry:
    """The geometry a dataset of `costmap_shape` grids with a central `patch` would have."""
    robot = make_dynamics(dynamics, parameters)
    shape = (*costmap_shape, *(OTHER_DIM_NODES,) * (robot.state_dim - 2))
    grid = StateGrid.for_costmap(robot, shape, resolution)
    slices = central_patch_slices(grid.shape, patch)
    coordinates = tuple(tuple(c[s].tolist()) for c, s in zip(grid.coordinates, slices, strict=True))
    nx, ny = costmap_shape
    return DatasetGeometry(robot, robot.state_names, (int(nx), int(ny)), float(resolution), coordinates)


def write_untrained_checkpoint(
    directory: str | os.PathLike[str],
    *,
    variant: Variant = "orn",
    geometry: DatasetGeometry | None = None,
    hidden: tuple[int, ...] | None = None,
    hyper: HyperNetworkConfig | None = None,
    seed: int = 0,
) -> Path:
    """Write a randomly initialised model (seeded) for `geometry` (default: Dubins, 100×100 at 0.06 m)."""
    geometry = geometry or untrained_geometry()
    main = geometry.main_network_spec() if hidden is None else geometry.main_network_spec(hidden=tuple(hidden))
    config = ModelConfig(variant, main, hyper or HyperNetworkConfig())
    torch.manual_seed(seed)
    model = CBFModel(config)
    record = TrainingRecord(geometry=geometry.record(), untrained=True, seed=seed)
    return write_checkpoint(directory, model, record)
