"""Where a dataset's costmaps come from: a forest, a warehouse, files, or the evaluation's scenes.

`CostmapSource` is a union discriminated on `source`. Every source gives how many
costmaps the dataset holds (`count`, indices 0..count−1), the window (`size_m`,
`resolution`; their ratio is the integer number of cells per side), the robot-radius
inflation and the free clearance disc around the robot. The library reads these
models in `orncbf.costmaps.sampling`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter, field_validator, model_validator

from schemas.base import StrictModel
from schemas.evaluation import World as EvaluationWorld

FILE_SUFFIXES = (".npy", ".png", ".pgm", ".yaml", ".yml")
CELLS_TOLERANCE = 1e-6  # relative: size_m / resolution may miss an integer by float rounding only


def _as_range(value: Any) -> Any:
    """A single number means the fixed range (value, value)."""
    return (value, value) if isinstance(value, int | float) and not isinstance(value, bool) else value


def _check_range(name: str, value: tuple[float, float], low: float = 0.0) -> tuple[float, float]:
    if not low < value[0] <= value[1]:
        raise ValueError(f"{name} = {value} must be (low, high) with {low} < low <= high")
    return value


class _CostmapSourceBase(StrictModel):
    count: int = Field(ge=1, description="costmaps in the dataset; costmap k depends only on (seed, k)")
    size_m: float = Field(default=6.0, gt=0, description="side of the square window (m)")
    resolution: float = Field(default=0.06, gt=0, description="m per cell")
    robot_radius: float = Field(default=0.0, ge=0, description="inflate obstacles by this radius (m)")
    clearance: float = Field(
        default=0.0, ge=0, description="radius (m) around the robot kept free, besides the robot's own cells"
    )

    @model_validator(mode="after")
    def _integer_cells(self) -> _CostmapSourceBase:
        cells = self.size_m / self.resolution
        if abs(cells - round(cells)) > CELLS_TOLERANCE * max(1.0, cells) or round(cells) < 2:
            raise ValueError(
                f"size_m / resolution = {self.size_m} / {self.resolution} = {cells:.6g} cells per side; "
                "it must be an integer >= 2 (e.g. 6.0 / 0.06 = 100, 6.0 / 0.075 = 80)"
            )
        return self

    @property
    def cells(self) -> int:
        """Cells per side."""
        return round(self.size_m / self.resolution)


class ForestSource(_CostmapSourceBase):
    """Cylinders seen from above. Give `radius` or `radius_range` (default radius 0.5 m, the
    paper's in-domain trunks), and `count_per_map` or `density` (discs per m² of the window
    grown by the largest radius; default 10 discs per map)."""

    source: Literal["forest"] = "forest"
    radius: float | None = Field(default=None, gt=0, description="fixed disc radius (m)")
    radius_range: tuple[float, float] | None = Field(default=None, description="uniform radius range (m)")
    count_per_map: int | None = Field(default=None, ge=0, description="discs per costmap")
    density: float | None = Field(default=None, ge=0, description="discs per m² (a Poisson count)")

    @model_validator(mode="before")
    @classmethod
    def _one_of_each(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for first, second, default in (("radius", "radius_range", 0.5), ("count_per_map", "density", 10)):
            given = [data.get(first) is not None, data.get(second) is not None]
            if all(given):
                raise ValueError(f"give {first} or {second}, not both")
            if not any(given):
                data[first] = default
        return data

    @field_validator("radius_range")
    @classmethod
    def _radius_range(cls, value: tuple[float, float] | None) -> tuple[float, float] | None:
        return None if value is None else _check_range("radius_range", value)

    @property
    def radius_bounds(self) -> tuple[float, float]:
        """(low, high) of the uniform radius draw; equal for a fixed radius."""
        if self.radius_range is not None:
            return self.radius_range
        assert self.radius is not None  # filled in by _one_of_each
        return self.radius, self.radius


class WarehouseSource(_CostmapSourceBase):
    """Racks in rows with aisles, cross-aisles, walls and boxes. Ranges are (low, high) metres,
    drawn uniformly per costmap; a single number fixes the value."""

    source: Literal["warehouse"] = "warehouse"
    aisle_width: tuple[float, float] = (1.6, 2.8)
    rack_depth: tuple[float, float] = (0.8, 1.4)
    rack_length: tuple[float, float] = Field(default=(2.0, 8.0), description="row segment between cross-aisles")
    cross_aisle_width: tuple[float, float] = (1.2, 2.0)
    box_count: tuple[int, int] = Field(default=(0, 4), description="boxes/pallets per costmap, inclusive")
    box_size: tuple[float, float] = Field(default=(0.4, 1.2), description="each side of a box (m)")
    wall_probability: float = Field(default=0.35, ge=0, le=1, description="for each of end and side wall")
    wall_thickness: float = Field(default=0.25, gt=0)

    @field_validator("aisle_width", "rack_depth", "rack_length", "cross_aisle_width", "box_size", mode="before")
    @classmethod
    def _number_is_range(cls, value: Any) -> Any:
        return _as_range(value)

    @field_validator("aisle_width", "rack_depth", "rack_length", "cross_aisle_width", "box_size")
    @classmethod
    def _positive_range(cls, value: tuple[float, float], info: Any) -> tuple[float, float]:
        return _check_range(info.field_name, value)

    @field_validator("box_count", mode="before")
    @classmethod
    def _count_is_range(cls, value: Any) -> Any:
        return _as_range(value)

    @field_validator("box_count")
    @classmethod
    def _box_count(cls, value: tuple[int, int]) -> tuple[int, int]:
        if not 0 <= value[0] <= value[1]:
            raise ValueError(f"box_count = {value} must be (low, high) with 0 <= low <= high")
        return value


class FilesSource(_CostmapSourceBase):
    """Windows cropped from `.npy`, `.png` or ROS map_server `.yaml` maps around free poses
    (`window="crop"`), or each file taken whole as one costmap (`window="whole"`)."""

    source: Literal["files"] = "files"
    paths: tuple[str, ...] = Field(min_length=1, description=".npy, .png, .pgm or ROS .yaml files")
    unknown: Literal["occupied", "free"] = Field(
        default="occupied", description="unknown cells and outside the map: occupied is the safe reading"
    )
    map_resolution: float | None = Field(
        default=None, gt=0, description="m/cell of .npy/.png files (ROS yaml carry their own); default resolution"
    )
    window: Literal["crop", "whole"] = "crop"
    png_threshold: float = Field(default=0.5, gt=0, le=1, description="a png pixel darker than this is occupied")
    resampling: Literal["conservative", "nearest"] = Field(
        default="conservative",
        description="conservative: a costmap cell is blocked when any map cell it overlaps is (thin walls stay)",
    )

    @field_validator("paths")
    @classmethod
    def _suffixes(cls, paths: tuple[str, ...]) -> tuple[str, ...]:
        for path in paths:
            if not path.lower().endswith(FILE_SUFFIXES):
                raise ValueError(f"paths entry {path!r} must end in one of {list(FILE_SUFFIXES)}")
        return paths

    @model_validator(mode="after")
    def _whole_needs_a_file_each(self) -> FilesSource:
        if self.window == "whole" and self.count > len(self.paths):
            raise ValueError(
                f"count = {self.count} exceeds the {len(self.paths)} paths: window 'whole' uses file k as costmap k"
            )
        return self


class ScenesSource(_CostmapSourceBase):
    """What the robot observes in the evaluation's worlds: costmap k draws a world (`world`, a
    `kind: forest` or `kind: warehouse` world of `schemas.evaluation`, the same parameters) from
    its own seed stream, disjoint from the scenario seeds, picks a free robot pose in it and
    returns the simulated sensor's window there. `robot_radius` is the sensor's inflation, as
    in the evaluation (`sensor.inflation` defaults to the robot radius)."""

    source: Literal["scenes"] = "scenes"
    world: EvaluationWorld = Field(description="the evaluation world to crop: {kind: forest|warehouse, ...}")
    near_obstacle_fraction: float = Field(
        default=0.5, ge=0, le=1, description="share of poses drawn within near_obstacle_distance of an obstacle"
    )
    near_obstacle_distance: float = Field(
        default=1.0, gt=0, description="gap (m) from the robot's disc to the nearest obstacle of a near pose"
    )


CostmapSource = Annotated[ForestSource | WarehouseSource | FilesSource | ScenesSource, Field(discriminator="source")]
COSTMAP_SOURCE = TypeAdapter(CostmapSource)


def parse_costmap_source(data: Any) -> ForestSource | WarehouseSource | FilesSource | ScenesSource:
    """Validate a dict (e.g. from a job spec) into the source it names."""
    return COSTMAP_SOURCE.validate_python(data)


def paper_warehouse(count: int = 2500) -> WarehouseSource:
    """The paper's ground-robot costmaps: 6×6 m at 0.06 m (100×100 cells)."""
    return WarehouseSource(count=count, size_m=6.0, resolution=0.06)


def paper_forest(count: int = 2000) -> ForestSource:
    """The paper's quadcopter costmaps: 6×6 m at 0.075 m (80×80 cells), trunks of radius 0.5 m."""
    return ForestSource(count=count, size_m=6.0, resolution=0.075, radius=0.5)


def out_of_domain_forest(count: int = 200) -> ForestSource:
    """The paper's out-of-domain forest: radii uniform in [0.2, 1.0] m, otherwise as `paper_forest`."""
    return ForestSource(count=count, size_m=6.0, resolution=0.075, radius_range=(0.2, 1.0))
