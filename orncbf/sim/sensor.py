"""The robot's local sensor: a robot-centred occupancy grid rasterised from the world.

The grid has the checkpoint's cells and resolution and the library's frame
(`docs/core.md`): aligned with the world axes, lower-left corner at
centre + (−H r/2, −W r/2), cell (i, j) the closed square
centre + origin + [i r, (i+1) r] × [j r, (j+1) r].

Rasterisation is `orncbf.raster.rasterise`, the rule the synthetic training costmaps
use too: a cell is occupied when its closed square comes within `inflation` (the robot
radius, so that h ≥ 0 means no collision) of an obstacle. Every point of an (inflated)
obstacle inside the window therefore lies in an occupied cell.

Alignment: with `align="robot"` (the default) the window is centred exactly on the robot,
so its cell edges move with it and two observations of one obstacle may rasterise it
differently by up to a cell; with `align="world"` the window's edges lie on the world
lattice (multiples of the resolution), as a rolling-window costmap keeps them: the centre is
the lattice point (or cell centre, for an odd size) nearest the robot, within half a cell of
it, and every observation of one obstacle marks the same world cells. The robot's state is
read relative to `Observation.centre` either way.

Limited field of view: with `fov_deg` < 360 a cell is known when its centre lies
within ±fov/2 of the heading and within `range_m`, or within `near_field_m` of the
robot (it knows the ground it stands on); every other cell is unknown and reported
occupied. There is no occlusion model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from orncbf.grid import cell_centres
from orncbf.raster import rasterise
from orncbf.sim.world import World

ALIGNMENTS = ("robot", "world")


class SensorError(ValueError):
    """A sensor that cannot be built: a bad size, resolution or field of view."""


@dataclass(frozen=True)
class Observation:
    """One occupancy grid (H, W) [ix, iy], taken at `time` with the robot at `centre` (world frame)."""

    occupancy: np.ndarray
    centre: np.ndarray  # (2,) world position of the grid's centre
    resolution: float
    time: float

    @property
    def origin(self) -> tuple[float, float]:
        """The lower-left corner in the robot-centred frame, as the SDF grid and the models use it."""
        h, w = self.occupancy.shape
        return (-h * self.resolution / 2.0, -w * self.resolution / 2.0)

    def cell_of(self, position: np.ndarray) -> tuple[int, int] | None:
        """The cell holding a world `position`, or None outside the window."""
        x0, y0 = self.origin
        i = math.floor((float(position[0]) - float(self.centre[0]) - x0) / self.resolution)
        j = math.floor((float(position[1]) - float(self.centre[1]) - y0) / self.resolution)
        h, w = self.occupancy.shape
        return (i, j) if 0 <= i < h and 0 <= j < w else None

    def occupied_at(self, position: np.ndarray) -> bool:
        cell = self.cell_of(position)
        return cell is not None and bool(self.occupancy[cell])


@dataclass(frozen=True)
class Sensor:
    """Rasterises `cells` (H, W) at `resolution` m/cell around the robot."""

    cells: tuple[int, int]
    resolution: float
    inflation: float = 0.0
    fov_deg: float = 360.0
    range_m: float = math.inf
    near_field_m: float = 0.5
    align: str = "robot"

    def __post_init__(self) -> None:
        if len(self.cells) != 2 or min(self.cells) < 2:
            raise SensorError(f"sensor.cells must be two sizes >= 2, got {self.cells!r}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise SensorError(f"sensor.resolution must be a finite number > 0 m/cell, got {self.resolution!r}")
        if not self.inflation >= 0:
            raise SensorError(f"sensor.inflation must be >= 0 m, got {self.inflation!r}")
        if not 0 < self.fov_deg <= 360:
            raise SensorError(f"sensor.fov_deg must be in (0, 360], got {self.fov_deg!r}")
        if not self.range_m > 0:
            raise SensorError(f"sensor.range_m must be > 0 m, got {self.range_m!r}")
        if not self.near_field_m >= 0:
            raise SensorError(f"sensor.near_field_m must be >= 0 m, got {self.near_field_m!r}")
        if self.align not in ALIGNMENTS:
            raise SensorError(f"sensor.align must be one of {', '.join(ALIGNMENTS)}, got {self.align!r}")

    @property
    def half_extent(self) -> float:
        return max(self.cells) * self.resolution / 2.0

    def observe(self, world: World, position: np.ndarray, heading: float, time: float = 0.0) -> Observation:
        """The grid centred on `position` (2,); `heading` (rad) matters only for a limited field of view."""
        centre = self.window_centre(np.asarray(position[:2], dtype=np.float64))
        occupancy = self.rasterise(world, centre)
        if self.fov_deg < 360.0 or math.isfinite(self.range_m):
            occupancy |= ~self.known_cells(heading)
        return Observation(occupancy, centre, self.resolution, float(time))

    def window_centre(self, position: np.ndarray) -> np.ndarray:
        """The world position (2,) of the window's centre for a robot at `position` (2,)."""
        if self.align == "robot":
            return position.astype(np.float64, copy=True)
        half = np.array(self.cells, dtype=np.float64) * self.resolution / 2.0
        corner = np.round((position - half) / self.resolution) * self.resolution  # on the lattice
        return corner + half

    def rasterise(self, world: World, centre: np.ndarray) -> np.ndarray:
        """Bool (H, W): cells whose closed square is within `inflation` of an obstacle."""
        local = world.near(centre, self.half_extent + self.inflation)
        return rasterise(self.cells, self.resolution, local.discs, local.rectangles, centre, self.inflation)

    def known_cells(self, heading: float) -> np.ndarray:
        """Bool (H, W): cells inside the field of view (or the near field)."""
        x = cell_centres(self.cells[0], self.resolution)[:, None]
        y = cell_centres(self.cells[1], self.resolution)[None, :]
        distance = np.hypot(x, y)
        bearing = np.arctan2(y, x) - heading
        off_axis = np.abs((bearing + np.pi) % (2 * np.pi) - np.pi)
        seen = (off_axis <= math.radians(self.fov_deg) / 2.0) & (distance <= self.range_m)
        return seen | (distance <= self.near_field_m)
