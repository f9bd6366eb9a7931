"""One paper-grid solve per robot and one paper-size training step, end to end, with peak memory.

    nice -n 5 python bench/peak_memory.py [--sections dubins double_integrator training] [--json OUT]
        [--position-boundary constant]

Each section runs in its own process, so its peak resident set (`ru_maxrss`) is its own; the
resident set after the imports and before the work is reported beside it. The solves are one
warehouse costmap on the Dubins grid (100×100×30 at 0.06 m) and one forest costmap on the double
integrator's (80×80×20×20 at 0.075 m), with the library's default settings (converged when max |ΔV|
on the 16×16 patch over 0.5 s is below 1e-3, at most 20 s; --position-boundary picks
`SolverSettings.position_boundary`); the step is the paper's Dubins step
(batch 16, 100×100 SDF, 7,680 points, the default model, Adam), as `train_throughput.py` times it.
CPU seconds (process time, all threads) are reported beside wall seconds: on a shared machine the
CPU figure is the steadier one. The compile (a solve of free space, which converges in one window)
is timed apart.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

PAPER_GRIDS = {"dubins_car": ((100, 100, 30), 0.06), "double_integrator_2d": ((80, 80, 20, 20), 0.075)}
SECTIONS = ("dubins", "double_integrator", "training")


def resident_mib() -> float:
    line = next(x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith("VmRSS:"))
    return int(line.split()[1]) / 1024


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def solve_section(dynamics_name: str, position_boundary: str) -> dict[str, Any]:
    import jax.numpy as jnp
    import numpy as np
    from solve_throughput import sample_costmaps

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings
    from orncbf.sdf import signed_distance

    jnp.zeros(()).block_until_ready()  # the backend exists before the resting figure
    shape, resolution = PAPER_GRIDS[dynamics_name]
    dynamics = make_dynamics(dynamics_name)
    occupancy = sample_costmaps(dynamics_name, 1, shape[0], resolution, seed=0)[0]
    resting = resident_mib()
    wall, cpu = time.perf_counter(), time.process_time()
    settings = SolverSettings(position_boundary=position_boundary)  # type: ignore[arg-type]
    solver = ReachabilitySolver(dynamics, StateGrid.for_costmap(dynamics, shape, resolution), settings)
    solver.solve(np.ones(shape[:2], dtype=np.float32))  # free space converges in one window: compiles
    compile_wall, compile_cpu = time.perf_counter() - wall, time.process_time() - cpu
    wall, cpu = time.perf_counter(), time.process_time()
    result = solver.solve(signed_distance(occupancy, resolution))
    return {
        "grid": list(shape),
        "position_boundary": position_boundary,
        "threads": len(os.sched_getaffinity(0)),
        "compile_wall_seconds": compile_wall,
        "compile_cpu_seconds": compile_cpu,
        "solve_wall_seconds": time.perf_counter() - wall,
        "solve_cpu_seconds": time.process_time() - cpu,
        "converged": result.converged,
        "horizon_seconds": -result.final_time,
        "steps": round(-result.final_time / solver.time_step),
        "last_delta": result.last_delta,
        "resting_rss_mib": resting,
        "peak_rss_mib": peak_mib(),
        "value_mib": np.asarray(result.value).nbytes / 2**20,
    }


def training_section() -> dict[str, Any]:
    import numpy as np
    import torch

    from orncbf.dynamics import DubinsCar
    from orncbf.grid import StateGrid, central_patch_slices
    from orncbf.losses import make_loss
    from orncbf.model import CBFModel, MainNetworkSpec, ModelConfig
    from orncbf.sdf import signed_distance

    torch.set_num_threads(1)
    grid = StateGrid.for_costmap(DubinsCar(), (100, 100, 30), 0.06)
    rng = np.random.default_rng(0)
    sdf = torch.tensor(np.stack([signed_distance(o, 0.06) for o in rng.uniform(size=(16, 100, 100)) < 0.02]))
    states = torch.tensor(grid.states(central_patch_slices(grid.shape, (16, 16))).reshape(1, -1, 3))
    states = states.to(torch.float32).expand(16, -1, -1)
    origin = torch.tensor([-3.0, -3.0])
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", MainNetworkSpec.for_state_grid(grid)))
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss = make_loss("rwmse")
    target = torch.randn(16, states.shape[1]) * 0.3
    resting = resident_mib()
    timings = []
    for _ in range(3):
        wall, cpu = time.perf_counter(), time.process_time()
        value = loss(model(sdf, states, origin, 0.06), target)
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        optimizer.step()
        timings.append((time.perf_counter() - wall, time.process_time() - cpu))
    return {
        "points_per_sample": int(states.shape[1]),
        "batch": 16,
        "wall_seconds_per_step": float(np.median([t[0] for t in timings[1:]])),
        "cpu_seconds_per_step": float(np.median([t[1] for t in timings[1:]])),
        "resting_rss_mib": resting,
        "peak_rss_mib": peak_mib(),
    }


RUNNERS = {
    "dubins": lambda boundary: solve_section("dubins_car", boundary),
    "double_integrator": lambda boundary: solve_section("double_integrator_2d", boundary),
    "training": lambda _: training_section(),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--json", type=Path, help="also write every figure here")
    parser.add_argument("--position-boundary", default="away_from_zero", help="SolverSettings.position_boundary")
    parser.add_argument("--section", choices=SECTIONS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.section:
        print(json.dumps(RUNNERS[args.section](args.position_boundary)))
        return 0
    figures: dict[str, Any] = {}
    for name in args.sections:
        before = os.getloadavg()
        command = [sys.executable, __file__, "--section", name, "--position-boundary", args.position_boundary]
        done = subprocess.run(command, capture_output=True, text=True, check=True)
        figures[name] = {**json.loads(done.stdout.strip().splitlines()[-1]), "load": [before, os.getloadavg()]}
        print(f"{name}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in
                                      figures[name].items()))  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
