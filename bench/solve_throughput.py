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
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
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
    args = parser.parse_args()

    shape = tuple(int(n) for n in args.grid.split(",")) if args.grid else PAPER[args.dynamics]["grid"]
    resolution = args.resolution or PAPER[args.dynamics]["resolution"]
    dynamics = make_dynamics(args.dynamics)
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    patch = central_patch_slices(shape, (16, 16))
    occupancies = sample_costmaps(args.dynamics, args.costmaps, shape[0], resolution, args.seed)
    sdfs = [signed_distance(o, resolution) for o in occupancies]
    print(f"# {args.dynamics} grid {shape} @ {resolution} m, accuracy {args.accuracy}, {args.costmaps} costmaps")
    print(f"# machine: {platform.machine()} {platform.processor() or ''} cores={__import__('os').cpu_count()}")

    reference_solver = ReachabilitySolver(
        dynamics, grid, SolverSettings(accuracy=args.accuracy, tolerance=1e-5, window=0.5, max_time=30.0)
    )
    references = []
    for sdf in sdfs:
        result = reference_solver.solve(sdf)
        references.append(result.value)
        print(f"reference: converged={result.converged} t={result.final_time:.1f}s last|ΔV|={result.last_delta:.1e}")

    # --- common pattern ----------------------------------------------------------------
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

    # --- orncbf: compile once (counted), converged horizon -------------------------------
    settings = SolverSettings(accuracy=args.accuracy, tolerance=args.tolerance, window=args.window)
    start = time.perf_counter()
    solver = ReachabilitySolver(dynamics, grid, settings)
    ours_errors, final_times = [], []
    for sdf, reference in zip(sdfs, references, strict=True):
        result = solver.solve(sdf)
        ours_errors.append(float(np.abs(result.value - reference)[patch].max()))
        final_times.append(result.final_time)
    ours_seconds = (time.perf_counter() - start) / len(sdfs)

    # --- augmented samples: the common pattern solves all 8; orncbf follows the plan -----
    # Timed end to end: transformed costmaps, their SDFs, the solves and the exact transforms.
    plan = augmentation_plan(dynamics, grid)
    solves_per_costmap = len({step.solve_element for step in plan})
    start = time.perf_counter()
    for occupancy in occupancies:
        solved = {
            element: solver.solve(signed_distance(transform_costmap(occupancy, element), resolution)).value
            for element in sorted({step.solve_element for step in plan})
        }
        augmented = [transform_values(dynamics, grid, solved[step.solve_element], step.derive_with) for step in plan]
        assert len(augmented) == 8
    ours_augmented_seconds = (time.perf_counter() - start) / (8 * len(occupancies))
    common_augmented_seconds = common_seconds  # each augmented costmap is one more full common-pattern solve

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
    }
    for key, value in figures.items():
        print(f"{key:40s} {value}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(figures, handle, indent=2)


if __name__ == "__main__":
    main()
