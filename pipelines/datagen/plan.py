"""The pure part of a job: its dynamics, grid, solver settings, augmentation plan and store layout,
and the map from a work item (one shard) to the store region it writes.

Nothing here imports Ray, zarr or JAX: the driver builds a `JobPlan` to create the
store and list the work, each worker builds the same plan from the same spec, and
tests check the shard map without either.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from orncbf.dynamics import ControlAffineDynamics, make_dynamics
from orncbf.grid import StateGrid
from orncbf.solver_settings import SolverSettings
from orncbf.store import DatasetLayout
from orncbf.store.attributes import spec_hash
from orncbf.symmetry import AugmentationStep, augmentation_plan
from schemas.datagen import UNHASHED_FIELDS, JobSpec

IDENTITY_ONLY = (AugmentationStep(element=0, solve_element=0, derive_with=0),)


@dataclass(frozen=True)
class ShardWork:
    """One work item: shard `shard_index` solves `costmaps` and writes store samples `samples`."""

    shard_index: int
    costmaps: range
    samples: slice

    @property
    def num_samples(self) -> int:
        return self.samples.stop - self.samples.start


@dataclass(frozen=True, eq=False)
class JobPlan:
    """Everything a spec fixes before any costmap is drawn."""

    spec: JobSpec
    dynamics: ControlAffineDynamics
    grid: StateGrid
    settings: SolverSettings
    augmentation: tuple[AugmentationStep, ...]
    layout: DatasetLayout

    @classmethod
    def from_spec(cls, spec: JobSpec) -> JobPlan:
        """The plan of a spec that passed `pipelines.datagen.validation` (raises on the first problem otherwise)."""
        dynamics = make_dynamics(spec.dynamics.name, spec.dynamics.parameters)
        resolution = spec.costmaps.resolution
        cells = spec.costmaps.cells
        grid = StateGrid.for_costmap(dynamics, spec.grid.shape, resolution, costmap_shape=(cells, cells))
        settings = SolverSettings.from_spec(spec.solver, patch=spec.grid.patch)
        # augment "dihedral": one solve per coset of the exact subgroup, the rest by exact
        # index permutation; a dynamics without symmetry roles solves all 8 costmaps.
        steps = tuple(augmentation_plan(dynamics, grid)) if spec.augment == "dihedral" else IDENTITY_ONLY
        layout = DatasetLayout.for_grid(
            grid,
            spec.grid.patch,
            num_source_costmaps=spec.costmaps.count,
            augment_factor=spec.augment_factor,
            shard_costmaps=spec.shards.size,
        )
        return cls(spec, dynamics, grid, settings, steps, layout)

    @property
    def spec_data(self) -> dict[str, Any]:
        """The spec as stored in the dataset (JSON types; its canonical JSON less `UNHASHED_FIELDS` is hashed)."""
        return self.spec.model_dump(mode="json")

    @property
    def spec_identity_hash(self) -> str:
        """The dataset's identity: the hash of the fields that decide the stored bytes."""
        return spec_hash(self.spec_data, UNHASHED_FIELDS)

    @property
    def solves_per_costmap(self) -> int:
        return sum(step.solved for step in self.augmentation)

    def work(self, shard_index: int) -> ShardWork:
        return shard_work(self.layout, shard_index)


def shard_work(layout: DatasetLayout, shard_index: int) -> ShardWork:
    """Work item → store region: shard k's costmaps and the samples they fill (`DatasetLayout`'s map)."""
    return ShardWork(shard_index, layout.shard_costmaps_range(shard_index), layout.shard_region(shard_index))


def sample_labels(layout: DatasetLayout, work: ShardWork) -> tuple[np.ndarray, np.ndarray]:
    """(source_index, transform) of every sample in `work.samples`, in store order (sample c·A + t)."""
    samples = np.arange(work.samples.start, work.samples.stop, dtype=np.int64)
    return samples // layout.augment_factor, (samples % layout.augment_factor).astype(np.int8)
