"""Which positional edge gives the double integrator's patch the value of a larger world?

    nice -n 10 python bench/di_boundary.py [--resolution 0.075] [--outer 12] [--first 0] [--costmaps 2]
        [--boundaries constant along_failure] [--json OUT]

The stored 1.2 m patch (16×16 nodes at 0.075 m) of a 6 m window depends, at its fast states
heading for an edge, on what lies beyond the window, which the costmap does not show; each
`SolverSettings.position_boundary` is a different guess at it (docs/benchmarks.md). Here the
window is continued: the discs forest costmap k (the paper's forest at --resolution, seed 0) was
drawn from are kept and a window of --outer m is solved around them, (a) with new discs outside
the costmap's sampling square at the costmap's own density ("forest": the world goes on as
observed), (b) with none ("free"). The outer grid's own edges lie (outer − 6) / 2 m beyond the
window's (3 m for 12 m), farther than the patch's fastest states reach (braking from 2 m/s at
1 m/s² takes 2 m); its patch, solved with `constant` and with `along_failure` edges (printed: how
far apart the two are), is the reference. Each boundary's 6 m solve, with the default stopping
rule, is compared with it on the patch: max and mean |ΔV|, the share of nodes off by more than
1.7e-3 m (the Dubins error bound of issue 15), and the share where the window's V is above the
reference by that much: it calls a state safer than the larger world makes it (optimistic),
which a safety filter trained on it inherits.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

BOUNDARIES = ("away_from_zero", "constant", "along_failure")
REFERENCE_BOUNDARIES = ("constant", "along_failure")
SIZE_M, VELOCITY_NODES, PATCH_M, BOUND = 6.0, 20, 1.2, 1.7e-3  # the paper's patch: 16 nodes at 0.075 m


def continued_discs(discs: np.ndarray, reach: float, outer_reach: float, density: float, seed: int) -> np.ndarray:
    """`discs` (N, 3) plus discs of the same radius drawn uniformly over the square of half side
    `outer_reach` outside the one of half side `reach`, at `density` per m² (a Poisson count)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    radius = float(discs[0, 2]) if len(discs) else 0.5
    added = []
    for _ in range(rng.poisson(density * ((2 * outer_reach) ** 2 - (2 * reach) ** 2))):
        while True:
            x, y = rng.uniform(-outer_reach, outer_reach, size=2)
            if max(abs(x), abs(y)) > reach:
                added.append((x, y, radius))
                break
    return np.concatenate([discs, np.array(added, dtype=np.float64).reshape(-1, 3)])


def patch_of(dynamics: Any, cells: int, resolution: float, sdf: np.ndarray, boundary: str) -> dict[str, Any]:
    from orncbf.grid import central_patch
    from orncbf.reachability import SolverSettings, solver_for

    side = round(PATCH_M / resolution)
    settings = SolverSettings(patch=(side, side), position_boundary=boundary)  # type: ignore[arg-type]
    solver = solver_for(dynamics, (cells, cells, VELOCITY_NODES, VELOCITY_NODES), resolution, settings)
    cpu = time.process_time()
    result = solver.solve(sdf)
    return {
        "patch": central_patch(result.value, (side, side)),
        "converged": result.converged,
        "final_time": result.final_time,
        "cpu_s": time.process_time() - cpu,
        "min_value": float(result.value.min()),
    }


def compared(patch: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    difference = patch - reference
    return {
        "max": float(np.abs(difference).max()),
        "mean": float(np.abs(difference).mean()),
        "off": float(np.mean(np.abs(difference) > BOUND)),
        "optimistic": float(np.mean(difference > BOUND)),
        "max_optimistic": float(max(difference.max(), 0.0)),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resolution", type=float, default=0.075, help="m/cell (the paper's: 0.075)")
    parser.add_argument("--costmaps", type=int, default=2)
    parser.add_argument("--first", type=int, default=0, help="index of the first forest costmap")
    parser.add_argument("--boundaries", nargs="+", choices=BOUNDARIES, default=list(BOUNDARIES))
    parser.add_argument("--outer", type=float, default=12.0, help="side (m) of the continued world's window")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    from orncbf.costmaps.sampling import CostmapSampler
    from orncbf.dynamics import make_dynamics
    from orncbf.raster import rasterise
    from orncbf.sdf import signed_distance
    from schemas.costmaps import ForestSource, paper_forest

    dynamics = make_dynamics("double_integrator_2d")
    paper = paper_forest().model_dump()
    source = ForestSource.model_validate({**paper, "resolution": args.resolution, "count": args.first + args.costmaps})
    cells, outer_cells = round(SIZE_M / args.resolution), round(args.outer / args.resolution)
    offset = (outer_cells - cells) // 2
    sampler = CostmapSampler(source)
    reach = SIZE_M / 2 + max(source.radius_bounds)  # where the costmap's discs were drawn
    assert source.count_per_map is not None
    density = source.count_per_map / (2 * reach) ** 2
    print(f"load {os.getloadavg()[0]:.1f}; a {cells}² window in a {outer_cells}² world at {args.resolution} m")
    rows: list[dict[str, Any]] = []
    for index in range(args.first, args.first + args.costmaps):
        occupancy = sampler.raw_occupancy(index, seed=0)
        discs = sampler.world(index, seed=0).discs
        window_sdf = signed_distance(occupancy, args.resolution)
        window = {b: patch_of(dynamics, cells, args.resolution, window_sdf, b) for b in args.boundaries}
        outer_reach = args.outer / 2 + max(source.radius_bounds)
        worlds = {"forest": continued_discs(discs, reach, outer_reach, density, index), "free": discs}
        for world, world_discs in worlds.items():
            outer = rasterise((outer_cells, outer_cells), args.resolution, discs=world_discs)
            inner = outer[offset : offset + cells, offset : offset + cells]
            assert np.array_equal(inner, occupancy), "the continued world does not hold the costmap"
            sdf = signed_distance(outer, args.resolution)
            references = {b: patch_of(dynamics, outer_cells, args.resolution, sdf, b) for b in REFERENCE_BOUNDARIES}
            reference = references["constant"]["patch"]
            spread = float(np.abs(reference - references["along_failure"]["patch"]).max())
            stops = ", ".join(
                f"{b} {r['converged']} at {r['final_time']:.2f} s ({r['cpu_s']:.0f} CPU s)"
                for b, r in references.items()
            )
            print(
                f"costmap {index}, {world} ({len(world_discs)} discs): reference {stops}; its edges {spread:.1e} apart"
            )
            for boundary in args.boundaries:
                solve = window[boundary]
                figures = compared(solve["patch"], reference)
                rows.append(
                    {
                        "costmap": index,
                        "world": world,
                        "boundary": boundary,
                        "reference_spread": spread,
                        **{key: solve[key] for key in ("converged", "final_time", "cpu_s", "min_value")},
                        **figures,
                    }
                )
                print(
                    f"  {boundary:>14}: converged {solve['converged']} at {solve['final_time']:.2f} s, "
                    f"max {figures['max']:.2e}, mean {figures['mean']:.1e}, off {100 * figures['off']:.2f} %, "
                    f"optimistic {100 * figures['optimistic']:.2f} % (up to {figures['max_optimistic']:.2e})"
                )
    for boundary in args.boundaries:
        for world in worlds:
            mine = [r for r in rows if r["boundary"] == boundary and r["world"] == world]
            print(
                f"{boundary:>14} vs {world:>6}: max {max(r['max'] for r in mine):.2e}, "
                f"mean off {100 * np.mean([r['off'] for r in mine]):.2f} %, "
                f"mean optimistic {100 * np.mean([r['optimistic'] for r in mine]):.2f} %"
            )
    print(f"load {os.getloadavg()[0]:.1f}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
