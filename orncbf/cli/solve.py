"""`orncbf solve`: the converged HJ value function of one occupancy grid, as .npz (+ plot).

The grid is a costmap file (`--occupancy`) or a robot-centred window cut from a large map
(`--map X.yaml --centre x,y --size M --resolution R`, resampled conservatively: a cell is
occupied when any map cell it overlaps is, so thin walls stay).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from orncbf.costmaps.files import load_map
from orncbf.costmaps.map_world import UNKNOWN_POLICIES, MapWorld
from orncbf.dynamics import make_dynamics
from orncbf.grid import StateGrid
from orncbf.sdf import signed_distance
from orncbf.solver_settings import ACCURACIES, POSITION_BOUNDARIES, SolverSettings

if TYPE_CHECKING:
    from schemas.solver import SolverSpec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from schemas.solver import SolverSpec  # the module itself stays importable without pydantic

    parser.add_argument("--dynamics", required=True, help="dubins_car, double_integrator_2d or package.module:Class")
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="a dynamics parameter, e.g. speed=0.4"
    )
    given = parser.add_mutually_exclusive_group(required=True)
    given.add_argument("--occupancy", type=Path, help="the costmap itself: .npy, .png, .pgm or ROS .yaml")
    given.add_argument("--map", type=Path, help="a large map to cut the costmap from: ROS .yaml, or .npy/.png/.pgm")
    parser.add_argument("--centre", help="with --map: the robot's position x,y (m, in the map's frame)")
    parser.add_argument("--size", type=float, help="with --map: the window's side (m)")
    parser.add_argument(
        "--resolution", type=float, help="m/cell: of a .npy/.png/.pgm --occupancy, or of the window cut by --map"
    )
    parser.add_argument("--map-resolution", type=float, help="m/cell of a .npy/.png/.pgm --map (a .yaml has its own)")
    parser.add_argument(
        "--unknown", choices=UNKNOWN_POLICIES, default="occupied", help="unknown map cells and beyond the map"
    )
    parser.add_argument("--grid", required=True, help="nodes per state dim, e.g. 100,100,30")
    parser.add_argument("--patch", default="16,16", help="central positional patch checked for convergence")
    for name, field in SolverSpec.model_fields.items():  # the job spec's `solver` options, as flags
        flag, default = "--" + name.replace("_", "-"), field.default
        choices = {"accuracy": ACCURACIES, "position_boundary": POSITION_BOUNDARIES}.get(name)
        options: dict[str, Any] = {"choices": choices} if choices else {"type": float}
        parser.add_argument(flag, help=f"{field.description} (default {default})", **options)
    parser.add_argument("--out", required=True, type=Path, help="output .npz")
    parser.add_argument("--plot", type=Path, help="also draw value slices with the zero level to this PNG")


def parse_ints(text: str, field: str) -> tuple[int, ...]:
    try:
        return tuple(int(part) for part in text.split(","))
    except ValueError:
        raise ValueError(f"--{field} must be comma-separated integers like 100,100,30, got {text!r}") from None


def parse_parameters(entries: list[str]) -> dict[str, Any]:
    """`--param NAME=VALUE` entries as constructor keyword arguments (VALUE read as JSON, else a string)."""
    parameters: dict[str, Any] = {}
    for entry in entries:
        name, equals, text = entry.partition("=")
        if not equals or not name.isidentifier():
            raise ValueError(f"--param must be NAME=VALUE, e.g. speed=0.4, got {entry!r}")
        try:
            parameters[name] = json.loads(text)
        except json.JSONDecodeError:
            parameters[name] = text
    return parameters


def solver_options(args: argparse.Namespace) -> SolverSpec:
    """--accuracy, --tolerance, --window, --max-time and --position-boundary (the defaults where not
    given), checked."""
    from pydantic import ValidationError

    from schemas.problems import describe_problems
    from schemas.solver import SolverSpec

    given = {name: getattr(args, name) for name in SolverSpec.model_fields if getattr(args, name) is not None}
    try:
        return SolverSpec.model_validate(given)
    except ValidationError as error:
        raise ValueError("; ".join(describe_problems(error, SolverSpec, flags=True))) from None


def parse_centre(text: str | None) -> tuple[float, float]:
    if text is None:
        raise ValueError("--map needs --centre x,y (the robot's position in the map's frame, m)")
    try:
        x, y = (float(part) for part in text.split(","))
    except ValueError:
        raise ValueError(f"--centre must be two numbers x,y (m), got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"--centre must be finite, got {text!r}")
    return x, y


def load_file(path: Path, resolution: float | None, flag: str) -> MapWorld:
    """`load_map`, where a ROS yaml's own resolution refuses `flag` instead of ignoring it."""
    if path.suffix.lower() not in (".yaml", ".yml"):
        if resolution is None and path.suffix.lower() in (".npy", ".png", ".pgm"):
            raise ValueError(f"{flag}: {path} has no resolution of its own; pass {flag} (m/cell)")
        return load_map(path, resolution)
    world = load_map(path)
    if resolution is not None:
        hint = (
            f"to resample it, cut a window: --map {path} --centre x,y --size M --resolution R"
            if flag == "--resolution"
            else "leave it out"
        )
        raise ValueError(f"{flag}: {path} carries its own resolution ({world.resolution:g} m/cell); {hint}")
    return world


def costmap_of(args: argparse.Namespace) -> tuple[np.ndarray, float, tuple[float, float] | None]:
    """(occupancy [ix, iy], resolution, centre or None) of `--occupancy`, or of the window `--map` cuts."""
    for name in ("resolution", "map_resolution", "size"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(
                f"--{name.replace('_', '-')} must be > 0 {'m' if name == 'size' else 'm/cell'}, got {value}"
            )
    if args.occupancy is not None:
        if args.centre is not None or args.size is not None or args.map_resolution is not None:
            raise ValueError("--centre, --size and --map-resolution cut a window out of --map; not with --occupancy")
        world = load_file(args.occupancy, args.resolution, "--resolution")
        return world.blocked(args.unknown), world.resolution, None
    centre = parse_centre(args.centre)
    if args.size is None:
        raise ValueError("--map needs --size M (the window's side, m)")
    world = load_file(args.map, args.map_resolution, "--map-resolution")
    resolution = args.resolution if args.resolution is not None else world.resolution
    cells = round(args.size / resolution)
    if abs(cells - args.size / resolution) > 1e-6 * max(1.0, cells) or cells < 2:
        raise ValueError(
            f"--size / --resolution = {args.size} / {resolution} = {args.size / resolution:.6g} cells; "
            "it must be an integer >= 2"
        )
    return world.window(centre, cells, resolution, args.unknown).occupancy, resolution, centre


def run(args: argparse.Namespace) -> int:
    if args.out.suffix != ".npz":
        raise ValueError(f"--out must end in .npz, got {str(args.out)!r}")
    parameters = parse_parameters(args.param)
    dynamics = make_dynamics(args.dynamics, parameters)
    occupancy, resolution, centre = costmap_of(args)
    grid = StateGrid.for_costmap(dynamics, parse_ints(args.grid, "grid"), resolution, costmap_shape=occupancy.shape)
    patch = parse_ints(args.patch, "patch")
    if len(patch) != 2:
        raise ValueError(f"--patch needs 2 integers (positional nodes), got {args.patch!r}")
    settings = SolverSettings.from_spec(solver_options(args), patch=(patch[0], patch[1]))
    from orncbf.reachability import ReachabilitySolver  # imports JAX: only once the arguments are valid

    solver = ReachabilitySolver(dynamics, grid, settings)
    sdf = signed_distance(occupancy, resolution)
    result = solver.solve(sdf)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {
        "value": result.value,
        "failure": solver.failure_function(sdf),
        "occupancy": occupancy,
        "sdf": sdf,
        "converged": np.asarray(result.converged),
        "final_time": np.asarray(result.final_time),
        "last_delta": np.asarray(result.last_delta),
        "resolution": np.asarray(resolution),
        "dynamics_parameters": np.asarray(sorted(f"{k}={v}" for k, v in dynamics.parameters().items())),
    }
    if centre is not None:
        arrays["centre"] = np.asarray(centre)  # the window's centre in the map's frame: px, py are relative to it
    arrays.update(zip(grid.state_names, grid.coordinates, strict=True))  # one 1-D coordinate array per state
    temporary = args.out.with_suffix(".partial.npz")
    np.savez_compressed(temporary, allow_pickle=False, **arrays)
    os.replace(temporary, args.out)  # never leave a half-written result under the final name
    state = "converged" if result.converged else "NOT converged"
    print(
        f"{args.out}: {state} at t = {result.final_time:.2f} s (last |ΔV| = {result.last_delta:.2e} m on the patch), "
        f"{result.seconds:.1f} s"
    )
    if args.plot is not None:
        from orncbf.plotting import plot_value_slices

        plot_value_slices(args.plot, grid, result.value, occupancy, title=f"{dynamics.name}: V and V = 0")
        print(f"{args.plot}: value slices")
    return 0
