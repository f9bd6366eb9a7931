"""The evaluation spec: which robot, which scenario sets, how the loop runs (`orncbf evaluate`).

Defaults are the paper's quadcopter experiment (sec. V-C): a double integrator, LQR with
Q = diag(10, 10, 1, 1) and R = diag(1, 1), the filter at 200 Hz with k = 0.7, the ECBF
with K = [1.0, 2.0], observations at 5 Hz. `specs/evaluate/` holds the two paper presets.

A scenario set draws `count` scenarios; scenario k depends only on (seed, k), so every
filter meets the same scenarios and any subset can run on any worker.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from schemas.base import StrictModel
from schemas.dynamics import DynamicsSpec, with_default_robot
from schemas.solver import SolverSpec
from schemas.spec_file import SpecError, validate_spec

DEFAULT_ROBOT = "double_integrator_2d"  # the paper's quadcopter experiment


class EvaluationSpecError(SpecError):
    """An evaluation spec that does not validate; the message lists every problem."""

    kind = "evaluation spec"


def _range(name: str, value: tuple[float, float], low: float = 0.0) -> tuple[float, float]:
    if not low <= value[0] <= value[1]:
        raise ValueError(f"{name} = {list(value)} must be (low, high) with {low} <= low <= high")
    return value


class ForestWorld(StrictModel):
    """Cylinders between start (0, 0) and goal (length, 0), centres uniform in the band
    x ∈ [margin, length − margin], |y| ≤ width/2. Give `radius` (paper in-domain: 0.5 m) or
    `radius_range` (out-of-domain: [0.2, 1.0])."""

    kind: Literal["forest"] = "forest"
    obstacles: int = Field(default=10, ge=0, description="cylinders per scenario (paper: 10)")
    radius: float | None = Field(default=None, gt=0, description="fixed radius (m)")
    radius_range: tuple[float, float] | None = Field(default=None, description="uniform radius range (m)")
    length: float = Field(default=14.0, gt=0, description="start-to-goal distance (m)")
    width: float = Field(default=4.0, gt=0, description="band of obstacle centres across the line (m)")
    margin: float = Field(default=2.0, ge=0, description="no centres this close to start or goal along the line (m)")
    clearance: float = Field(default=1.0, ge=0, description="free gap around start and goal (m)")
    gap: float = Field(default=0.0, ge=0, description="least gap between two cylinders (m)")

    @model_validator(mode="after")
    def _one_radius(self) -> ForestWorld:
        if self.radius is not None and self.radius_range is not None:
            raise ValueError("give radius or radius_range, not both")
        if self.radius_range is not None:
            _range("radius_range", self.radius_range)
            if self.radius_range[0] <= 0:
                raise ValueError(f"radius_range = {list(self.radius_range)} must be > 0")
        if 2 * self.margin >= self.length:
            raise ValueError(f"margin = {self.margin} leaves no room in length = {self.length} (2·margin < length)")
        return self

    @property
    def radius_bounds(self) -> tuple[float, float]:
        if self.radius_range is not None:
            return self.radius_range
        radius = 0.5 if self.radius is None else self.radius
        return radius, radius


class WarehouseWorld(StrictModel):
    """A walled hall [0, length] × [−width/2, width/2] with racks (long rectangles, along x or y)
    and boxes placed at random, start near x = start_x and goal near x = length − start_x,
    both at |y| ≤ lateral, and every element at least `gap` from the others. The first
    `blocking` racks stand across the straight start-goal line, so that no scenario is won by
    driving straight."""

    kind: Literal["warehouse"] = "warehouse"
    length: float = Field(default=18.0, gt=0)
    width: float = Field(default=10.0, gt=0)
    wall_thickness: float = Field(default=0.25, gt=0)
    blocking: int = Field(default=1, ge=0, description="racks placed across the start-goal line (in its middle 30 %)")
    racks: tuple[int, int] = Field(default=(3, 5), description="further racks per scenario, inclusive range")
    rack_depth: tuple[float, float] = (0.8, 1.2)
    rack_length: tuple[float, float] = (2.0, 4.0)
    boxes: tuple[int, int] = Field(default=(2, 4), description="boxes per scenario, inclusive range")
    box_size: tuple[float, float] = (0.4, 1.0)
    gap: float = Field(default=1.5, ge=0, description="least free gap between two elements and to the walls (m)")
    start_x: float = Field(default=2.0, gt=0, description="start distance from the x = 0 wall (m)")
    lateral: float = Field(default=2.0, ge=0, description="|y| range of start and goal (m)")
    clearance: float = Field(default=2.5, ge=0, description="free radius around start and goal (m)")
    heading_spread_deg: float = Field(default=20.0, ge=0, le=180, description="initial heading ± this about +x")

    @field_validator("racks", "boxes")
    @classmethod
    def _counts(cls, value: tuple[int, int]) -> tuple[int, int]:
        if not 0 <= value[0] <= value[1]:
            raise ValueError(f"{list(value)} must be (low, high) counts with 0 <= low <= high")
        return value

    @field_validator("rack_depth", "rack_length", "box_size")
    @classmethod
    def _sizes(cls, value: tuple[float, float], info: Any) -> tuple[float, float]:
        _range(info.field_name, value)
        if value[0] <= 0:
            raise ValueError(f"{info.field_name} = {list(value)} must be > 0")
        return value

    @model_validator(mode="after")
    def _fits(self) -> WarehouseWorld:
        if 2 * self.start_x >= self.length or 2 * self.lateral >= self.width:
            raise ValueError(
                f"start_x = {self.start_x} and lateral = {self.lateral} must fit in the hall "
                f"(2·start_x < length = {self.length}, 2·lateral < width = {self.width})"
            )
        return self


World = Annotated[ForestWorld | WarehouseWorld, Field(discriminator="kind")]


class ScenarioSet(StrictModel):
    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")
    count: int = Field(ge=1, description="scenarios in the set")
    seed: int = Field(default=0, ge=0)
    world: World = ForestWorld()

    @field_validator("world", mode="before")
    @classmethod
    def _forest_by_default(cls, value: Any) -> Any:
        return {"kind": "forest", **value} if isinstance(value, dict) and "kind" not in value else value


class SensorSpec(StrictModel):
    """The local occupancy grid. `cells`/`resolution` default to the checkpoint's observation."""

    rate_hz: float = Field(default=5.0, gt=0, description="observation rate (paper: 5 Hz quadcopter, 20 Hz ground)")
    cells: int | None = Field(default=None, ge=2, description="cells per side; None: the checkpoint's")
    resolution: float | None = Field(default=None, gt=0, description="m/cell; None: the checkpoint's")
    inflation: float | None = Field(default=None, ge=0, description="grow obstacles by this (m); None: robot_radius")
    fov_deg: float = Field(default=360.0, gt=0, le=360, description="field of view about the heading")
    range_m: float | None = Field(default=None, gt=0, description="sensing range (m); None: the whole window")
    near_field_m: float = Field(default=0.5, ge=0, description="always-known radius with a limited field of view")
    align: Literal["robot", "world"] = Field(
        default="robot",
        description="window centred on the robot, or its cell edges on the world lattice (a rolling-window costmap)",
    )


class ControlSpec(StrictModel):
    rate_hz: float = Field(default=200.0, gt=0, description="filter (and integration) rate")
    alpha: float = Field(default=0.7, ge=0, description="k in α(h) = k·h (paper: 0.7 quadcopter, 2.6 ground)")
    ecbf_gains: tuple[float, float] = Field(default=(1.0, 2.0), description="ECBF K = [k0, k1] on [h, ḣ]")
    lqr_q: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0)
    lqr_r: tuple[float, float] = (1.0, 1.0)
    heading_gain: float = Field(default=1.0, gt=0, description="Dubins nominal ω = k·heading error (1/s)")

    @field_validator("ecbf_gains", "lqr_q", "lqr_r")
    @classmethod
    def _positive(cls, value: tuple[float, ...], info: Any) -> tuple[float, ...]:
        if not all(v > 0 for v in value):
            raise ValueError(f"{info.field_name} = {list(value)} must all be > 0")
        return value


class OracleSpec(SolverSpec):
    """The per-observation HJ solve: the solver options and its grid. `nodes`: grid nodes of
    the non-positional dims (None: the checkpoint's, else 18 headings or 11×11 velocities).
    It is slow (one HJ solve per observation), so `scenarios` caps how many scenarios per set
    it runs."""

    nodes: tuple[int, ...] | None = None
    scenarios: int | None = Field(default=None, ge=1, description="first scenarios per set for the oracle; None: all")
    patch: tuple[int, int] = Field(default=(8, 8), description="positional patch checked for convergence")


class StallSpec(StrictModel):
    """The stalled outcome (`orncbf.sim.StallRule`): the robot's mean speed over the last
    `duration` s, from its positions, below `speed` while away from the goal (the LQR + CBF-QP
    deadlock). 0.05 m/s over 3 s: a robot at rest or chattering in place; no robot on its way
    moves that slowly (the quadcopter's LQR starts at 1 m/s², the Dubins car drives at constant
    speed and so never stalls: one that circles ends as a timeout)."""

    speed: float = Field(default=0.05, gt=0, allow_inf_nan=False, description="m/s: slower than this is stalled")
    duration: float = Field(
        default=3.0, gt=0, allow_inf_nan=False, description="s the robot must stay that slow (≥ time_limit: never)"
    )


class MPCSpec(StrictModel):
    """The SDF-MPC and DCBF-MPC planners (`orncbf.evaluation.sdf_mpc`; paper sec. V-B: 0.1 s steps,
    replanned at 20 Hz). Every method with a planner runs once per horizon in `horizons`."""

    horizons: tuple[int, ...] = Field(default=(10,), min_length=1, description="prediction steps N, one run each")
    step_s: float = Field(default=0.1, gt=0, allow_inf_nan=False, description="s per prediction step")
    rate_hz: float = Field(default=20.0, gt=0, allow_inf_nan=False, description="replanning rate")
    margin: float = Field(default=0.1, ge=0, allow_inf_nan=False, description="kept: d̂(p_k) ≥ margin (m)")
    goal_weight: float = Field(default=1.0, gt=0, allow_inf_nan=False, description="on Σ‖p_k − goal‖²")
    control_weight: float = Field(default=0.1, ge=0, allow_inf_nan=False, description="on Σ ω_k²")
    # γ tuned once on a held-out set (seed 1000, 8 warehouse scenarios, N = 10): 0.1 reached 2 / 8,
    # 0.2, 0.3 and 0.5 none (docs/evaluation.md)
    gamma: float = Field(default=0.1, gt=0, le=1, description="DCBF-MPC: h(x_{k+1}) ≥ (1 − γ) h(x_k)")
    max_solve_s: float = Field(default=0.05, gt=0, allow_inf_nan=False, description="IPOPT CPU-time limit per solve")
    max_iter: int = Field(default=100, ge=1, description="IPOPT iteration limit per solve")

    @field_validator("horizons")
    @classmethod
    def _horizons(cls, horizons: tuple[int, ...]) -> tuple[int, ...]:
        if any(n < 1 for n in horizons) or len(set(horizons)) != len(horizons):
            raise ValueError(f"horizons {list(horizons)}: each must be a distinct number of steps >= 1")
        return horizons


class EvaluationSpec(StrictModel):
    name: str = Field(default="evaluation", min_length=1)
    dynamics: DynamicsSpec = DynamicsSpec(name=DEFAULT_ROBOT)
    robot_radius: float = Field(default=0.0, ge=0, description="collision radius of the robot (m)")
    goal_tolerance: float = Field(default=0.3, gt=0, description="reached within this distance of the goal (m)")
    time_limit: float = Field(default=40.0, gt=0, description="s per scenario")
    stall: StallSpec | None = Field(default=StallSpec(), description="the stalled outcome; null: runs end as timeouts")
    sets: tuple[ScenarioSet, ...] = Field(min_length=1)
    sensor: SensorSpec = SensorSpec()
    control: ControlSpec = ControlSpec()
    oracle: OracleSpec = OracleSpec()
    mpc: MPCSpec = MPCSpec()
    filters: tuple[str, ...] = Field(default=("orn", "on", "ecbf", "none"), min_length=1)
    margin: float | None = Field(
        default=None,
        ge=0,
        allow_inf_nan=False,
        description="δ (m) the learned filters subtract from h; None: each checkpoint's calibrated δ (0 if none)",
    )
    trajectory_plots: int = Field(default=3, ge=0, description="scenarios per set drawn with their observations")
    series_rate_hz: float = Field(default=20.0, gt=0, description="h and state kept at this rate in results.json")

    @field_validator("dynamics", mode="before")
    @classmethod
    def _default_robot(cls, dynamics: Any) -> Any:
        return with_default_robot(dynamics, DEFAULT_ROBOT)

    @field_validator("filters")
    @classmethod
    def _known_filters(cls, filters: tuple[str, ...]) -> tuple[str, ...]:
        # The accepted names are the library's registry of methods, which builds them; imported
        # here, when a spec names its filters, so that the other schemas never load the library.
        from orncbf.evaluation.filters import METHOD_NAMES

        unknown = [f for f in filters if f not in METHOD_NAMES]
        if unknown or len(set(filters)) != len(filters):
            raise ValueError(f"filters {list(filters)}: each must appear once and be one of {list(METHOD_NAMES)}")
        return filters

    @model_validator(mode="after")
    def _unique_sets(self) -> EvaluationSpec:
        names = [s.name for s in self.sets]
        if len(set(names)) != len(names):
            raise ValueError(f"set names {names} must be unique")
        return self


def parse_evaluation_spec(data: Any, source: str | None = None) -> EvaluationSpec:
    """Validate a mapping (from YAML or JSON), or raise EvaluationSpecError listing every problem."""
    return validate_spec(EvaluationSpec, data, EvaluationSpecError, source)
