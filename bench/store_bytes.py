"""Bytes per sample of the dataset store against raw float32, on real solved samples.

Samples are costmaps from the paper's generators, their SDFs and converged value
functions (orncbf's solver), stored with `orncbf.store` (Blosc zstd-5, bit-shuffle,
one inner chunk per sample). Augmented copies are permutations of a solved sample's
values, so they compress like it: this stores the solved samples alone (augment 1).

    python bench/store_bytes.py --dynamics dubins_car --costmaps 4
    python bench/store_bytes.py --dynamics double_integrator_2d --grid 40,40,20,20 --costmaps 2
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from orncbf.costmaps.forest import sample_forest
from orncbf.costmaps.warehouse import sample_warehouse
from orncbf.dynamics import make_dynamics
from orncbf.grid import StateGrid, central_patch
from orncbf.reachability import SolverSettings, solver_for
from orncbf.sdf import signed_distance
from orncbf.store import DatasetLayout, create_store

FOREST_TRUNKS = 4  # per costmap: a few trunks within reach of the patch


def forest(rng: np.random.Generator, cells: int, resolution: float) -> np.ndarray:
    return sample_forest(rng, cells, resolution, count=FOREST_TRUNKS)


PAPER: dict[str, dict[str, Any]] = {
    "dubins_car": {"grid": (100, 100, 30), "resolution": 0.06, "costmaps": sample_warehouse},
    "double_integrator_2d": {"grid": (80, 80, 20, 20), "resolution": 0.075, "costmaps": forest},
}


def solved_shard(dynamics_name: str, shape: tuple[int, ...], resolution: float, count: int, seed: int) -> dict:
    dynamics = make_dynamics(dynamics_name, {})
    solver = solver_for(dynamics, shape, resolution, SolverSettings())
    occupancy = np.stack(
        [PAPER[dynamics_name]["costmaps"](np.random.default_rng([seed, k]), shape[0], resolution) for k in range(count)]
    )
    sdf = np.stack([signed_distance(o, resolution) for o in occupancy])
    results = [solver.solve(s) for s in sdf]
    return {
        "occupancy": occupancy,
        "sdf": sdf,
        "value": np.stack([central_patch(r.value) for r in results]),
        "source_index": np.arange(count),
        "transform": np.zeros(count, dtype=np.int8),
        "converged": np.array([r.converged for r in results]),
        "final_time": np.array([r.final_time for r in results]),
        "last_delta": np.array([r.last_delta for r in results]),
        "solve_seconds": np.array([r.seconds for r in results]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dynamics", choices=sorted(PAPER), default="dubins_car")
    parser.add_argument("--grid", help="nodes per state dim, e.g. 40,40,20,20 (default: the paper's)")
    parser.add_argument("--resolution", type=float, help="m/cell (default: the paper's)")
    parser.add_argument("--costmaps", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    paper = PAPER[args.dynamics]
    shape = tuple(int(n) for n in args.grid.split(",")) if args.grid else paper["grid"]
    resolution = args.resolution or paper["resolution"]

    start = time.perf_counter()
    arrays = solved_shard(args.dynamics, shape, resolution, args.costmaps, args.seed)
    solve_seconds = time.perf_counter() - start
    grid = StateGrid.for_costmap(make_dynamics(args.dynamics, {}), shape, resolution)
    layout = DatasetLayout.for_grid(
        grid, (16, 16), num_source_costmaps=args.costmaps, augment_factor=1, shard_costmaps=args.costmaps
    )
    with tempfile.TemporaryDirectory() as directory:
        root = Path(directory) / "d.zarr"
        create_store(root, layout, {"bench": "store_bytes"}).write_shard(0, arrays)
        stored = {
            field.name: sum(p.stat().st_size for p in (root / field.name / "c").rglob("*") if p.is_file())
            for field in layout.fields
        }
    n = layout.num_samples
    rows = {}
    for field in layout.fields:
        elements = int(np.prod(field.sample_shape, dtype=np.int64))
        rows[field.name] = {
            "stored_B_per_sample": round(stored[field.name] / n, 1),
            "raw_float32_B_per_sample": 4 * elements,
            "ratio_vs_float32": round(4 * elements * n / max(stored[field.name], 1), 2),
        }
    total_stored = sum(stored.values()) / n
    total_raw = sum(r["raw_float32_B_per_sample"] for r in rows.values())
    print(
        json.dumps(
            {
                "dynamics": args.dynamics,
                "grid": list(shape),
                "resolution": resolution,
                "samples": n,
                "converged": int(arrays["converged"].sum()),
                "solve_seconds": round(solve_seconds, 1),
                "fields": rows,
                "total": {
                    "stored_B_per_sample": round(total_stored, 1),
                    "raw_float32_B_per_sample": total_raw,
                    "ratio_vs_float32": round(total_raw / total_stored, 2),
                },
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
