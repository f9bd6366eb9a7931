"""The dataset-generation job spec: what to solve, how to shard it, what each worker gets.

`JobSpec` is the contract between `orncbf datagen run|submit` and the store: it is
stored in the dataset, and the SHA-256 of its canonical JSON (sorted keys, no
whitespace) less `UNHASHED_FIELDS` is the dataset's identity, so resuming with a spec
that would store other bytes is refused.

Defaults reproduce the paper. Without `grid` or `costmaps`, a built-in robot gets its
paper preset: Dubins on 100×100×30 over 2,500 warehouse costmaps of 6 m at 0.06 m,
the double integrator on 80×80×20×20 over 2,000 forest costmaps at 0.075 m; both
augmented ×8 by the symmetries of the square, with a 16×16 stored patch. Checks that
need orncbf (the dynamics imports, the grid fits it and the costmaps) live in
`pipelines.datagen.validation`.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from schemas.base import StrictModel
from schemas.costmaps import CostmapSource, paper_forest, paper_warehouse
from schemas.dynamics import BUILTIN_DYNAMICS, DynamicsSpec, with_default_robot
from schemas.grid import PAPER_GRID_SHAPES, GridSpec
from schemas.solver import SolverSpec
from schemas.spec_file import SpecError

# Fields that change no stored byte: a label, and how the work is scheduled (a shard's bytes
# depend on the spec and its index alone). The dataset's identity leaves them out, so a
# resume may change them. `shards` stays in (the shard size fixes the layout), and so does
# `workers.num_gpus`: GPU numerics differ from CPU numerics.
UNHASHED_FIELDS: tuple[str, ...] = ("name", "workers.num_cpus", "workers.jax_threads", "workers.max_retries")
PAPER_COSTMAPS = {"dubins_car": paper_warehouse, "double_integrator_2d": paper_forest}
DEFAULT_ROBOT = "dubins_car"


class JobSpecError(SpecError):
    """An unreadable or invalid job spec; the message lists every problem, one per line."""

    kind = "job spec"


class ShardSpec(StrictModel):
    size: int = Field(default=10, ge=1, description="source costmaps per shard (the unit of work and of storage)")


class WorkerSpec(StrictModel):
    """What each Ray worker reserves and how many threads its solver may use."""

    num_cpus: float = Field(default=1.0, gt=0, description="CPUs reserved per worker")
    num_gpus: float = Field(default=0.0, ge=0, description="GPUs per worker; > 0 runs JAX on the GPU")
    jax_threads: int | None = Field(
        default=None, ge=1, description="XLA CPU threads per worker; default: num_cpus rounded down (at least 1)"
    )
    max_retries: int = Field(default=3, ge=0, description="re-runs of a shard whose worker process died")

    @property
    def threads(self) -> int:
        return self.jax_threads if self.jax_threads is not None else max(1, int(self.num_cpus))


class JobSpec(StrictModel):
    name: str = Field(min_length=1, description="a label for the dataset")
    dynamics: DynamicsSpec = Field(default_factory=lambda: DynamicsSpec(name=DEFAULT_ROBOT))
    grid: GridSpec = Field(description="state grid; default: the robot's paper grid")
    costmaps: CostmapSource = Field(description="costmap source; default: the robot's paper costmaps")
    augment: Literal["dihedral", "none"] = Field(
        default="dihedral", description="dihedral: each costmap under all 8 symmetries of the square; none: as drawn"
    )
    solver: SolverSpec = Field(default_factory=SolverSpec, description="how each costmap is solved")
    shards: ShardSpec = Field(default_factory=ShardSpec)
    seed: int = Field(default=0, ge=0, description="costmap k is drawn from (seed, k) alone")
    workers: WorkerSpec = Field(default_factory=WorkerSpec)

    @model_validator(mode="before")
    @classmethod
    def _paper_defaults(cls, data: Any) -> Any:
        return with_paper_defaults(data)

    @property
    def augment_factor(self) -> int:
        return 8 if self.augment == "dihedral" else 1


def with_paper_defaults(data: Any) -> Any:
    """`data` with the default robot, and the robot's paper grid shape and costmaps, filled in
    where absent.

    Paper defaults only for a built-in robot; a user class must give both. A `grid` without
    `shape` takes the paper shape; `costmaps` is filled only when absent as a whole.
    """
    if not isinstance(data, dict):
        return data
    data = {**data, "dynamics": with_default_robot(data.get("dynamics", {}), DEFAULT_ROBOT)}
    name = data["dynamics"].get("name") if isinstance(data["dynamics"], dict) else None
    if name not in BUILTIN_DYNAMICS:
        return data
    grid = data.get("grid", {})
    if isinstance(grid, dict) and "shape" not in grid:
        data["grid"] = {"shape": PAPER_GRID_SHAPES[name], **grid}
    if "costmaps" not in data:
        data["costmaps"] = PAPER_COSTMAPS[name]().model_dump(mode="json")
    return data
