"""Dataset-solve throughput: orncbf's solver against the common hj_reachability pattern.

Common pattern: a new `value_postprocessor` closure per costmap (so `hj.solve`
recompiles every time), a fixed 6 s horizon, one costmap at a time, and every
augmented costmap solved afresh. orncbf: one compile per (dynamics, grid,
settings), a horizon that ends when the stored patch has converged, and exact
symmetry transforms where the grid allows them.

Both use the same costmaps, grid and accuracy preset. Error is the max |V − V_ref|
on the stored patch, V_ref from the same scheme run to a tight tolerance (1e-5 per
window, up to 30 s), so it measures what the horizon choice costs.

    python bench/solve_throughput.py --dynamics dubins_car --costmaps 4
    python bench/solve_throughput.py --dynamics double_integrator_2d --grid 40,40,12,12 --resolution 0.15
    taskset -c 1 python bench/solve_throughput.py --skip-common --upwinds hj_reachability orncbf  # old vs new kernel

--upwinds runs orncbf's solver once per upwind implementation (`SolverSettings.upwind`), the
solves of each costmap one after the other so that both see the same load; CPU seconds
(process time) are reported beside wall seconds, as on a shared machine they are the steadier.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import hj_reachability as hj
import jax.numpy as jnp
import numpy as np

from orncbf.costmaps.sampling import sample_costmaps as sample_costmaps_from
from orncbf.dynamics import make_dynamics
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.reachability import ReachabilitySolver, SolverSettings
from orncbf.sdf import signed_distance
from orncbf.symmetry import augmentation_plan, transform_costmap, transform_values
from schemas.costmaps import paper_forest, paper_warehouse

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the tests' hj_reachability adapter

PAPER = {
    "dubins_car": {"grid": (100, 100, 30), "resolution": 0.06},
    "double_integrator_2d": {"grid": (80, 80, 20, 20), "resolution": 0.075},
}


def sample_costmaps(dynamics_name: str, count: int, cells: int, resolution: float, seed: int) -> list[np.ndarray]:
    """The paper's sources (warehouse for the ground robot, forest for the quadcopter) at this grid's size."""
    preset = paper_warehouse if dynamics_name == "dubins_car" else paper_forest
    source = preset(count).model_copy(update={"size_m": cells * resolution, "resolution": resolution})
    return [costmap.occupancy for costmap in sample_costmaps_from(source, range(count), seed)]


def common_pattern_solve(hj_dynamics, hj_grid, accuracy: str, failure: np.ndarray, horizon: float) -> np.ndarray:
    failure_array = jnp.asarray(failure)
    # a new closure per costmap: the pattern this benchmark measures (hj.solve recompiles)
    settings = hj.SolverSettings.with_accuracy(accuracy, value_postprocessor=lambda t, v: jnp.minimum(v, failure_array))
    times = np.array([0.0, -horizon])
    values = hj.solve(settings, hj_dynamics, hj_grid, times, failure_array, progress_bar=False)
    return np.asarray(values[-1])


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo), or the platform's processor string."""
    try:
        with open("/proc/cpuinfo") as handle:
            return next(line.split(":", 1)[1].strip() for line in handle if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor()


def time_solver(build, dynamics, grid, occupancies: list, resolution: float) -> tuple[ReachabilitySolver, dict]:
    """A solver built and compiled (counted in the per-costmap figure), each costmap solved, then every
    augmented sample of each costmap made (the plan's solves and the exact transforms); CPU and wall s."""
    wall, cpu = time.perf_counter(), time.process_time()
    solver = build()
    solver.solve(np.ones(grid.shape[:2], dtype=np.float32))  # free space: one window, compiles
    compile_wall, compile_cpu = time.perf_counter() - wall, time.process_time() - cpu
    results = [solver.solve(signed_distance(o, resolution)) for o in occupancies]
    costmap_wall, costmap_cpu = time.perf_counter() - wall, time.process_time() - cpu
    plan = augmentation_plan(dynamics, grid)
    wall, cpu = time.perf_counter(), time.process_time()
    for occupancy in occupancies:
        solved = {
            element: solver.solve(signed_distance(transform_costmap(occupancy, element), resolution)).value
            for element in sorted({step.solve_element for step in plan})
        }
        augmented = [transform_values(dynamics, grid, solved[step.solve_element], step.derive_with) for step in plan]
        assert len(augmented) == 8
    samples = 8 * len(occupancies)
    return solver, {
        "compile_wall_seconds": compile_wall,
        "compile_cpu_seconds": compile_cpu,
        "wall_seconds_per_costmap": costmap_wall / len(occupancies),
        "cpu_seconds_per_costmap": costmap_cpu / len(occupancies),
        "wall_seconds_per_augmented_sample": (time.perf_counter() - wall) / samples,
        "cpu_seconds_per_augmented_sample": (time.process_time() - cpu) / samples,
        "final_times": [r.final_time for r in results],
        "values": [r.value for r in results],
        "load_after": os.getloadavg(),
    }


def march(solver: ReachabilitySolver, start: np.ndarray, failure: np.ndarray, tolerance: float) -> tuple:
    """The solver's windows from `start` (not F) until max |ΔV| on the patch < tolerance: (V, steps)."""
    values, failure_array, steps = jnp.asarray(start), jnp.asarray(failure), 0
    for count in solver._windows():  # the solver's own window loop, from a given start
        values, delta = solver._advance(values, failure_array, jnp.int32(count))
        steps += count
        if float(delta) < tolerance:
            break
    return np.asarray(values), steps


def prolong(coarse: np.ndarray) -> np.ndarray:
    """Coarse values on 2× coarser cell-centred positions, linear onto the fine nodes (ends extrapolated).
    Each coarse node lies halfway between two fine ones, at 1/4 and 3/4 of a coarse cell."""
    values = coarse
    for axis in (0, 1):
        v = np.moveaxis(values, axis, 0)
        before = np.concatenate([2 * v[:1] - v[1:2], v[:-1]])
        after = np.concatenate([v[1:], 2 * v[-1:] - v[-2:-1]])
        fine = np.empty((2 * v.shape[0], *v.shape[1:]), v.dtype)
        fine[0::2], fine[1::2] = 0.75 * v + 0.25 * before, 0.75 * v + 0.25 * after
        values = np.moveaxis(fine, 0, axis)
    return values


def coarse_to_fine(solver, dynamics, grid, sdfs: list, references: list, patch: tuple) -> dict:
    """A warm start: solve on a grid with half the positional nodes (the SDF averaged over 2×2 cells),
    prolong, min with F, then converge on the fine grid; against the plain solve from V = F. The
    fine solve is also run to 1e-5 from the warm start: it must reach the reference's fixed point."""
    shape = grid.shape
    coarse = ReachabilitySolver(
        dynamics,
        StateGrid.for_costmap(dynamics, (shape[0] // 2, shape[1] // 2, *shape[2:]), 2 * grid.resolution),
        replace(solver.settings, patch=(solver.settings.patch[0] // 2, solver.settings.patch[1] // 2)),
    )
    tolerance = solver.settings.tolerance
    rows = []
    for sdf, reference in zip(sdfs, references, strict=True):
        failure = solver.failure_function(sdf)
        coarse_sdf = 0.25 * (sdf[0::2, 0::2] + sdf[1::2, 0::2] + sdf[0::2, 1::2] + sdf[1::2, 1::2])
        coarse_failure = coarse.failure_function(coarse_sdf)
        march(coarse, coarse_failure, coarse_failure, 1e9)  # compiles
        cpu = time.process_time()
        plain, plain_steps = march(solver, failure, failure, tolerance)
        plain_cpu = time.process_time() - cpu
        cpu = time.process_time()
        coarse_values, coarse_steps = march(coarse, coarse_failure, coarse_failure, tolerance)
        start = np.minimum(prolong(coarse_values), failure)
        warm, warm_steps = march(solver, start, failure, tolerance)
        warm_cpu = time.process_time() - cpu
        tight, _ = march(solver, start, failure, 1e-5)
        rows.append({
            "plain_steps": plain_steps, "plain_cpu_seconds": plain_cpu,
            "coarse_steps": coarse_steps, "warm_fine_steps": warm_steps, "warm_cpu_seconds": warm_cpu,
            "plain_max_patch_error": float(np.abs(plain - reference)[patch].max()),
            "warm_max_patch_error": float(np.abs(warm - reference)[patch].max()),
            "prolonged_max_patch_error": float(np.abs(start - reference)[patch].max()),
            "warm_tight_vs_reference_max_patch_difference": float(np.abs(tight - reference)[patch].max()),
        })  # fmt: skip
        print(f"coarse-to-fine: {rows[-1]}")
    return {"coarse_to_fine": rows}


def time_in_checkout(checkout: str, args: argparse.Namespace, occupancies: list) -> dict:
    """`time_solver` with the orncbf of another checkout (e.g. main, the code before a change), in a subprocess."""
    with tempfile.TemporaryDirectory() as scratch:
        inputs, outputs = Path(scratch) / "occupancies.npy", Path(scratch) / "values.npy"
        np.save(inputs, np.stack(occupancies))
        command = [sys.executable, __file__, "--internal-solve", str(inputs), str(outputs),
                   "--dynamics", args.dynamics, "--accuracy", args.accuracy, "--tolerance", str(args.tolerance),
                   "--window", str(args.window), *(["--grid", args.grid] if args.grid else []),
                   *(["--resolution", str(args.resolution)] if args.resolution else [])]  # fmt: skip
        env = {**os.environ, "PYTHONPATH": str(Path(checkout).resolve())}
        done = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
        entry = json.loads(done.stdout.strip().splitlines()[-1])
        entry["values"] = list(np.load(outputs))
    print(f"against {entry.pop('orncbf')}: {entry['cpu_seconds_per_augmented_sample']:.3f} CPU s per augmented sample")
    return entry


def internal_solve(args: argparse.Namespace, shape: tuple, resolution: float) -> None:
    """The subprocess of `time_in_checkout`: only what every checkout's orncbf has (no new settings)."""
    import orncbf

    dynamics = make_dynamics(args.dynamics)
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    settings = SolverSettings(accuracy=args.accuracy, tolerance=args.tolerance, window=args.window)
    inputs, outputs = args.internal_solve
    occupancies = list(np.load(inputs))
    _, entry = time_solver(lambda: ReachabilitySolver(dynamics, grid, settings), dynamics, grid, occupancies,
                           resolution)  # fmt: skip
    np.save(outputs, np.stack(entry.pop("values")))
    print(json.dumps({**entry, "orncbf": orncbf.__file__}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dynamics", default="dubins_car", choices=sorted(PAPER))
    parser.add_argument("--costmaps", type=int, default=4)
    parser.add_argument("--grid", default=None, help="comma-separated nodes per dim (default: the paper's)")
    parser.add_argument("--resolution", type=float, default=None)
    parser.add_argument("--accuracy", default="high")
    parser.add_argument("--tolerance", type=float, default=1e-3)
    parser.add_argument("--window", type=float, default=0.5)
    parser.add_argument("--horizon", type=float, default=6.0, help="the common pattern's fixed horizon (s)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=0, help="also time solve_batch over this many costmaps")
    parser.add_argument("--json", default=None, help="also write the figures here")
    parser.add_argument("--skip-common", action="store_true", help="do not run the common hj_reachability pattern")
    parser.add_argument("--against", help="also time the orncbf of this checkout (e.g. /path/to/main), in a subprocess")
    parser.add_argument("--internal-solve", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--coarse-to-fine", action="store_true", help="also time a warm start from a 2x coarser grid")
    parser.add_argument(
        "--upwinds", nargs="+", choices=("orncbf", "hj_reachability"), default=["orncbf"],
        help="orncbf's solver with each upwind implementation, side by side (the first is the one batched)",
    )  # fmt: skip
    args = parser.parse_args()

    shape = tuple(int(n) for n in args.grid.split(",")) if args.grid else PAPER[args.dynamics]["grid"]
    resolution = args.resolution or PAPER[args.dynamics]["resolution"]
    if args.internal_solve:
        internal_solve(args, shape, resolution)
        return
    dynamics = make_dynamics(args.dynamics)
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    patch = central_patch_slices(shape, (16, 16))
    occupancies = sample_costmaps(args.dynamics, args.costmaps, shape[0], resolution, args.seed)
    sdfs = [signed_distance(o, resolution) for o in occupancies]
    print(f"# {args.dynamics} grid {shape} @ {resolution} m, accuracy {args.accuracy}, {args.costmaps} costmaps")
    affinity = len(os.sched_getaffinity(0))
    print(f"# machine: {platform.machine()} {cpu_model()} cores={os.cpu_count()} affinity={affinity}")
    load_before = os.getloadavg()
    print(f"# load average before: {load_before}")

    reference_solver = ReachabilitySolver(
        dynamics, grid, SolverSettings(accuracy=args.accuracy, tolerance=1e-5, window=0.5, max_time=30.0)
    )
    references = []
    for sdf in sdfs:
        result = reference_solver.solve(sdf)
        references.append(result.value)
        print(f"reference: converged={result.converged} t={result.final_time:.1f}s last|ΔV|={result.last_delta:.1e}")

    # --- common pattern ----------------------------------------------------------------
    common_seconds, common_errors = float("nan"), [float("nan")]
    if not args.skip_common:
        from tests.orncbf.reference_hj_dynamics import HJDynamics

        hj_dynamics, hj_grid = HJDynamics(dynamics), grid.to_hj()
        start = time.perf_counter()
        common_errors = []
        for sdf, reference in zip(sdfs, references, strict=True):
            value = common_pattern_solve(
                hj_dynamics, hj_grid, args.accuracy, reference_solver.failure_function(sdf), args.horizon
            )
            common_errors.append(float(np.abs(value - reference)[patch].max()))
        common_seconds = (time.perf_counter() - start) / len(sdfs)

    # --- orncbf: compile once (counted), converged horizon, per upwind implementation -----
    plan = augmentation_plan(dynamics, grid)
    solves_per_costmap = len({step.solve_element for step in plan})
    timed: dict[str, dict] = {}
    if args.against:
        timed["against"] = time_in_checkout(args.against, args, occupancies)
    solvers = {}
    for upwind in args.upwinds:
        settings = SolverSettings(accuracy=args.accuracy, tolerance=args.tolerance, window=args.window, upwind=upwind)
        solvers[upwind], timed[upwind] = time_solver(lambda s=settings: ReachabilitySolver(dynamics, grid, s),
                                                     dynamics, grid, occupancies, resolution)  # fmt: skip
    for entry in timed.values():
        entry["max_patch_error"] = max(
            float(np.abs(v - r)[patch].max()) for v, r in zip(entry.pop("values"), references, strict=True)
        )
    first = args.upwinds[0]
    solver = solvers[first]
    ours_seconds = timed[first]["wall_seconds_per_costmap"]
    ours_errors = [timed[first]["max_patch_error"]]
    final_times = timed[first]["final_times"]
    ours_augmented_seconds = timed[first]["wall_seconds_per_augmented_sample"]
    common_augmented_seconds = common_seconds  # each augmented costmap is one more full common-pattern solve

    coarse_figures = coarse_to_fine(solver, dynamics, grid, sdfs, references, patch) if args.coarse_to_fine else {}

    # --- batched solves: one vmapped call against the same costmaps one at a time ------
    batch_figures = {}
    if args.batch > 1:
        batch_sdfs = np.stack(sdfs[: args.batch])
        solver.solve_batch(batch_sdfs[:1])  # compile the batched program outside the timing
        solver.solve_batch(batch_sdfs)  # (a new batch size is a new shape: compile it too)
        start = time.perf_counter()
        batched = solver.solve_batch(batch_sdfs)
        batch_seconds = (time.perf_counter() - start) / len(batch_sdfs)
        start = time.perf_counter()
        singles = [solver.solve(sdf) for sdf in batch_sdfs]
        single_seconds = (time.perf_counter() - start) / len(batch_sdfs)
        batch_figures = {
            "batch_size": len(batch_sdfs),
            "batched_seconds_per_costmap": batch_seconds,
            "single_seconds_per_costmap": single_seconds,
            "batch_speedup": single_seconds / batch_seconds,
            "batch_vs_single_max_difference": max(
                float(np.abs(b.value - s.value)[patch].max()) for b, s in zip(batched, singles, strict=True)
            ),
        }

    figures = {
        "dynamics": args.dynamics,
        "grid": list(shape),
        "resolution": resolution,
        "accuracy": args.accuracy,
        "costmaps": args.costmaps,
        "common_seconds_per_costmap": common_seconds,
        "ours_seconds_per_costmap": ours_seconds,
        "common_costmaps_per_hour": 3600 / common_seconds,
        "ours_costmaps_per_hour": 3600 / ours_seconds,
        "speedup_per_costmap": common_seconds / ours_seconds,
        "common_max_patch_error": max(common_errors),
        "ours_max_patch_error": max(ours_errors),
        "ours_final_times": final_times,
        "solves_per_8_augmented": solves_per_costmap,
        "common_seconds_per_augmented_sample": common_augmented_seconds,
        "ours_seconds_per_augmented_sample": ours_augmented_seconds,
        "speedup_per_augmented_sample": common_augmented_seconds / ours_augmented_seconds,
        **batch_figures,
        **{f"{label}_{name}": value for label, entry in timed.items() for name, value in entry.items()},
        **{
            f"{label}_over_{first}_cpu_per_augmented_sample": entry["cpu_seconds_per_augmented_sample"]
            / timed[first]["cpu_seconds_per_augmented_sample"]
            for label, entry in timed.items()
            if label != first
        },
        **coarse_figures,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_before": load_before,
        "load_after": os.getloadavg(),
    }
    for key, value in figures.items():
        print(f"{key:40s} {value}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
