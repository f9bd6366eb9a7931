"""HTTP contracts of the model server (`services/model_server`): grids in, main networks out.

Grids come in two JSON layouts (plus `.npy` / `.png` uploads, which are bytes, not JSON):

* `OccupancyGrid`: `{"occupancy": [[0, 1, ...], ...], "resolution": 0.06}`, indexed
  [ix][iy] (the first index is x), robot-centred: the grid's centre is the robot.
* `RosOccupancyGrid`: the `nav_msgs/OccupancyGrid` message as rosbridge writes it,
  `info.width`, `info.height`, `info.resolution`, `info.origin` (a pose) and a row-major
  int8 `data` (data[row * width + col], row along y; −1 unknown, 0–100 percent). Fields
  this server does not use (`header.stamp`, `info.map_load_time`, ...) are ignored.

The weights response is the runtime payload (its format, activation and outputs declared
once in `orncbf.runtime.payload_format`, parsed by `orncbf.runtime.payload`) plus
`checkpoint` (the checkpoint id) and `frame` (the frame its states live in), so
`MainNetwork.from_payload(response)` takes it as is.

Bounds here are what any server accepts; a server's own limits (batch size, states per
request, body bytes) are lower or equal and are listed by `GET /v1/model`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag

from orncbf.checkpoints.margin import SafetyMargin
from orncbf.runtime.payload_format import Activation, Output, PayloadFormat

UnknownCells = Literal["occupied", "free", "reject"]
MAX_CELLS_PER_SIDE = 2048
MAX_BATCH = 256
MAX_STATES = 100_000
# The union tags of `GridInput`; error locations drop them (they are not fields).
GRID_TAGS = ("OccupancyGrid", "RosOccupancyGrid")


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class _RosMessage(BaseModel):
    """ROS messages carry fields that differ between ROS 1 and ROS 2 bridges; unused ones are ignored."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)


class _Response(BaseModel):
    model_config = ConfigDict(extra="allow")


# --- grids ----------------------------------------------------------------------------

Cell = Annotated[float, Field(ge=0, le=1, description="0 free, 1 occupied (true/false are accepted too)")]
CellColumn = Annotated[list[Cell], Field(min_length=2, max_length=MAX_CELLS_PER_SIDE)]


class OccupancyGrid(_Request):
    """A robot-centred occupancy grid, indexed [ix][iy]."""

    occupancy: list[CellColumn] = Field(
        min_length=2,
        max_length=MAX_CELLS_PER_SIDE,
        description="occupancy[ix][iy]: the first index runs along x, the second along y; 0 free, 1 occupied",
    )
    resolution: float = Field(gt=0, le=100, description="metres per cell; must be the checkpoint's resolution")


# Metres (or rad, m/s for the other states): far beyond any map, small enough that the
# featurisation's (x − offset)·scale cannot overflow to infinity and answer NaN.
MAX_COORDINATE = 1e6
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]


class RosPoint(_RosMessage):
    x: Coordinate = 0.0
    y: Coordinate = 0.0
    z: Coordinate = 0.0


class RosQuaternion(_RosMessage):
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


class RosPose(_RosMessage):
    position: RosPoint = Field(default_factory=RosPoint)
    orientation: RosQuaternion = Field(
        default_factory=RosQuaternion, description="must be the identity: only axis-aligned grids are accepted"
    )


class RosHeader(_RosMessage):
    frame_id: str = Field(default="", max_length=256, description="the frame of info.origin; echoed in the response")


class RosMapMetaData(_RosMessage):
    resolution: float = Field(gt=0, le=100, description="metres per cell")
    width: int = Field(ge=2, le=MAX_CELLS_PER_SIDE, description="cells along x (columns)")
    height: int = Field(ge=2, le=MAX_CELLS_PER_SIDE, description="cells along y (rows)")
    origin: RosPose = Field(
        default_factory=RosPose, description="pose of cell (0, 0)'s outer corner in header.frame_id"
    )


class RosOccupancyGrid(_RosMessage):
    """`nav_msgs/OccupancyGrid` in rosbridge JSON: data[row * width + col], −1 unknown, 0..100 occupied percent."""

    header: RosHeader = Field(default_factory=RosHeader)
    info: RosMapMetaData
    data: list[Annotated[int, Field(ge=-1, le=100)]] = Field(
        max_length=MAX_CELLS_PER_SIDE**2, description="row-major int8: data[row * width + col], row along y"
    )


def _grid_kind(value: Any) -> str | None:
    if isinstance(value, dict):
        return GRID_TAGS[1] if "info" in value or "data" in value else GRID_TAGS[0]
    if isinstance(value, OccupancyGrid | RosOccupancyGrid):
        return type(value).__name__
    return None


GridInput = Annotated[
    Annotated[OccupancyGrid, Tag(GRID_TAGS[0])] | Annotated[RosOccupancyGrid, Tag(GRID_TAGS[1])],
    Discriminator(
        _grid_kind,
        custom_error_type="grid_layout",
        custom_error_message="a grid is an object: {occupancy, resolution} or a ROS OccupancyGrid {info, data}",
    ),
]


class WeightsBatchRequest(_Request):
    grids: list[GridInput] = Field(min_length=1, max_length=MAX_BATCH, description="each answered in order")


FiniteState = Annotated[list[Coordinate], Field(min_length=1, max_length=64)]


class EvaluateRequest(_Request):
    grid: GridInput
    states: list[FiniteState] = Field(
        min_length=1,
        max_length=MAX_STATES,
        description="states in the response's frame, each with the checkpoint's state_names (GET /v1/model)",
    )


# --- responses ------------------------------------------------------------------------


class Featurisation(_Response):
    offset: list[float]
    scale: list[float]
    periodic: list[bool]


class Layer(_Response):
    weight: list[list[float]] = Field(description="(out, in), nn.Linear layout")
    bias: list[float]


class SDFGrid(_Response):
    values: list[list[float]] = Field(description="d̄[ix][iy] at cell centres, metres, positive in free space")
    resolution: float
    origin: list[float] = Field(min_length=2, max_length=2, description="the grid's lower-left corner (m)")


class Frame(_Response):
    """Where the payload's states live: "robot" (robot-centred, the grid's centre) or a ROS frame id."""

    frame_id: str
    grid_centre: list[float] = Field(min_length=2, max_length=2, description="the grid's centre in this frame (m)")


class WeightsResponse(_Response):
    """The main network for one grid, exactly what `orncbf.runtime.MainNetwork.from_payload` consumes."""

    format: PayloadFormat
    variant: Literal["orn", "on"]
    state_names: list[str]
    input: Featurisation
    layers: list[Layer]
    activation: Activation
    output: Output
    sdf: SDFGrid
    margin: float = Field(
        default=0.0, ge=0, description="δ (m), the checkpoint's safety margin: the runtime returns h − δ (∇h unchanged)"
    )
    checkpoint: str = Field(description="the id (manifest sha256) of the checkpoint that emitted it")
    frame: Frame


class WeightsBatchResponse(_Response):
    items: list[WeightsResponse]


class EvaluateResponse(_Response):
    checkpoint: str
    state_names: list[str]
    frame: Frame
    h: list[float] = Field(description="h(x) per state; h < 0 inside observed obstacles (variant orn)")
    gradient: list[list[float]] = Field(description="∇h(x) per state, one entry per state name")
    outside_window: list[int] = Field(
        default_factory=list,
        description="indices of the states whose position lies outside the grid's window: h there extrapolates "
        "beyond anything the model observed (it is trained near the window's centre)",
    )


class CheckpointInfo(_Response):
    id: str = Field(description="manifest sha256")
    format: str
    created: str | None = None
    epoch: int | None = None
    untrained: bool = False
    metrics: dict[str, Any] = Field(default_factory=dict)
    package_versions: dict[str, str] = Field(default_factory=dict)


class DynamicsInfo(_Response):
    name: str
    parameters: dict[str, Any]
    state_names: list[str]
    control_names: list[str]


class ObservationInfo(_Response):
    shape: list[int] = Field(description="cells [nx, ny]; a grid must have exactly this shape")
    resolution: float = Field(description="metres per cell; a grid must have exactly this resolution")
    origin: list[float]
    convention: str


class GridPolicy(_Response):
    occupied_threshold: int = Field(description="a ROS cell with value >= this (percent) is occupied")
    unknown_cells: UnknownCells = Field(description="how ROS cells of value -1 are read")
    png_threshold: float = Field(description="a .png pixel darker than this fraction of white is occupied")


class Limits(_Response):
    max_body_bytes: int = Field(description="the largest body any endpoint accepts (see body_bytes)")
    body_bytes: dict[str, int] = Field(
        default_factory=dict, description="per POST endpoint: bodies above this get 413 (from the grid shape)"
    )
    max_concurrent: int = Field(
        default=0, description="requests under /v1 in progress at once; more get 503 with Retry-After"
    )
    max_batch: int
    max_states: int


class ModelInfo(_Response):
    # `margin` is the library's dataclass itself; its descriptions are the docstrings under its fields.
    model_config = ConfigDict(extra="allow", use_attribute_docstrings=True)

    checkpoint: CheckpointInfo
    variant: Literal["orn", "on"]
    margin: SafetyMargin | None = Field(
        default=None, description="the calibrated safety margin δ and its certificate; null: not calibrated (δ = 0)"
    )
    dynamics: DynamicsInfo
    observation: ObservationInfo
    payload_format: str
    grid_policy: GridPolicy
    limits: Limits


class Health(_Response):
    status: Literal["ok"]


class Readiness(_Response):
    status: Literal["ready", "loading", "failed"]
    checkpoint: str | None = None
    detail: str | None = None


class ErrorDetail(_Response):
    code: str = Field(description="machine-readable, e.g. invalid_grid, payload_too_large, unsupported_media_type")
    message: str = Field(description="what was wrong, naming the field and the value")
    field: str | None = Field(default=None, description="where in the request, e.g. grid.occupancy[3][4]")
    expected: str | None = Field(default=None, description="what would have been accepted")


class ErrorResponse(_Response):
    error: ErrorDetail
