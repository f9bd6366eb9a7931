"""A job spec file → a checked `JobSpec`, with every problem listed at once.

Two passes, both always run: pydantic checks each field (`schemas.datagen`), then the
checks that need orncbf run on every section that parsed on its own — the dynamics
imports and validates, the grid has one node count per state, its positional nodes are
the costmap's cells, the patch is centred, the state names can name store arrays, file
sources load. A problem names the field, the value and what is accepted.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import BaseModel, TypeAdapter, ValidationError

from orncbf.costmaps import CostmapError, CostmapSampler
from orncbf.costmaps.map_files import MapFilesError
from orncbf.dynamics import ControlAffineDynamics, DynamicsError, make_dynamics
from orncbf.grid import GridError, StateGrid, central_patch_slices
from orncbf.store import DatasetLayout, StoreError
from schemas.costmaps import COSTMAP_SOURCE, FilesSource, ScenesSource
from schemas.datagen import JobSpec, JobSpecError, with_paper_defaults
from schemas.dynamics import DynamicsSpec
from schemas.grid import GridSpec
from schemas.problems import describe_problems
from schemas.spec_file import read_spec_file


def load_spec(path: str | Path) -> JobSpec:
    data = read_spec_file(path, JobSpecError)
    return parse_spec(with_map_paths_from(data, Path(path).parent), source=str(path))


def with_map_paths_from(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """`data` with a `files` source's relative `paths` made absolute against `folder` (the spec's),
    so a spec reads the same maps from any working directory and on every worker."""
    costmaps = data.get("costmaps")
    if not isinstance(costmaps, dict) or costmaps.get("source") != "files":
        return data
    if not isinstance(costmaps.get("paths"), list):
        return data  # pydantic names the problem
    relative = [isinstance(p, str) and not Path(p).is_absolute() for p in costmaps["paths"]]
    paths = [str(folder.resolve() / p) if r else p for p, r in zip(costmaps["paths"], relative, strict=True)]
    return {**data, "costmaps": {**costmaps, "paths": paths}}


def parse_spec(data: dict[str, Any], source: str = "<spec>") -> JobSpec:
    """The checked spec, or a `JobSpecError` listing every problem of both passes."""
    problems: list[str] = []
    spec: JobSpec | None = None
    try:
        spec = JobSpec.model_validate(data)
    except ValidationError as error:
        problems.extend(describe_problems(error, JobSpec))
    problems.extend(problem for problem in cross_check(data) if problem not in problems)
    if problems:
        raise JobSpecError(problems, source=source)
    assert spec is not None
    return resolved(spec)


def resolved(spec: JobSpec) -> JobSpec:
    """`spec` with every dynamics parameter written out, so that the stored spec (and its hash)
    is the same whether a default was given or left out."""
    dynamics = make_dynamics(spec.dynamics.name, spec.dynamics.parameters)
    return spec.model_copy(update={"dynamics": DynamicsSpec(name=spec.dynamics.name, parameters=dynamics.parameters())})


def cross_check(data: dict[str, Any]) -> list[str]:
    """The checks that need orncbf, on each section of `data` that parses on its own."""
    data = with_paper_defaults(data)
    dynamics_spec = _section(DynamicsSpec, data["dynamics"])
    grid = _section(GridSpec, data.get("grid"))
    costmaps = _section(COSTMAP_SOURCE, data.get("costmaps"))
    problems = []
    dynamics: ControlAffineDynamics | None = None
    if dynamics_spec is not None:
        try:
            dynamics = make_dynamics(dynamics_spec.name, dynamics_spec.parameters)
        except DynamicsError as error:
            problems.append(f"dynamics: {error}")
        except Exception as error:  # a user class's own code failed while importing or being checked
            problems.append(f"dynamics {dynamics_spec.name!r} could not be built: {type(error).__name__}: {error}")
    if grid is not None:
        try:
            central_patch_slices(grid.shape, grid.patch)
        except GridError as error:
            problems.append(f"grid.patch = {list(grid.patch)}: {error}")
    if grid is not None and costmaps is not None and tuple(grid.shape[:2]) != (costmaps.cells, costmaps.cells):
        problems.append(
            f"grid.shape = {list(grid.shape)}: the first two (positional) node counts must equal the costmap's "
            f"cells per side, costmaps.size_m / costmaps.resolution = {costmaps.size_m} / {costmaps.resolution} "
            f"= {costmaps.cells}, i.e. [{costmaps.cells}, {costmaps.cells}, ...]"
        )
    if dynamics is not None and grid is not None:
        problems.extend(_grid_fits_dynamics(dynamics, grid, costmaps.resolution if costmaps else 1.0))
    if isinstance(costmaps, FilesSource):
        try:
            CostmapSampler(costmaps)  # loads every file once
        except MapFilesError as error:
            problems.extend(f"costmaps.paths[{index}]: {message}" for index, message in error.problems)
        except CostmapError as error:
            problems.append(f"costmaps.paths: {error}")
    if isinstance(costmaps, ScenesSource):
        try:  # one world and pose: a robot_radius or clearance no pose of the world allows shows here
            CostmapSampler(costmaps).sample(0, data["seed"] if isinstance(data.get("seed"), int) else 0)
        except CostmapError as error:
            problems.append(f"costmaps.world: {error}")
    return problems


def _grid_fits_dynamics(dynamics: ControlAffineDynamics, grid: GridSpec, resolution: float) -> list[str]:
    if len(grid.shape) != dynamics.state_dim:
        return [
            f"grid.shape = {list(grid.shape)} has {len(grid.shape)} node counts but {dynamics.name} has "
            f"{dynamics.state_dim} states {list(dynamics.state_names)}: give one count per state"
        ]
    try:
        state_grid = StateGrid.for_costmap(dynamics, grid.shape, resolution)
        central_patch_slices(grid.shape, grid.patch)
    except GridError:
        return []  # a bad patch is reported on its own
    try:  # the state names become store array names
        DatasetLayout.for_grid(state_grid, grid.patch, num_source_costmaps=1, augment_factor=1, shard_costmaps=1)
    except StoreError as error:
        return [f"dynamics {dynamics.name!r}: {error}"]
    return []


def _section(model: type[BaseModel] | TypeAdapter[Any], value: Any) -> Any:
    """`value` validated as one section, or None if it is absent or invalid (pass 1 reported it)."""
    if value is None:
        return None
    validate: Callable[[Any], Any] = model.validate_python if isinstance(model, TypeAdapter) else model.model_validate
    try:
        return validate(value)
    except ValidationError:
        return None
