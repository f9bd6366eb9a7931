"""The prepared accelerator run (issue 15): paper-size solves and training steps beside the paper's RTX 3090.

    bash bench/device_run.sh [--wheel PATH]... [--json OUT]     # one NVIDIA GPU, JAX and torch with CUDA
    bash bench/device_run.sh --cpu                             # tiny grids, a few steps: the test suite's check

Sections, each in its own process (so that each peak memory is its own and JAX and torch
do not share a GPU allocator):

- dubins: the paper grid (100×100×30 at 0.06 m, warehouse costmaps) solved one costmap
  at a time and in one `solve_batch`, every augmented sample made (the solves the symmetry
  plan needs, their SDFs, the exact transforms); seconds per augmented sample.
- double_integrator: one paper-grid solve (80×80×20×20 at 0.075 m, a forest costmap),
  converged; one solve gives all 8 augmented samples.
- training: 50 optimizer steps of the paper's Dubins model (batch 16, 100×100 SDF,
  16×16×30 points, every point), synthetic targets; the 20,000-sample epoch (1,250 steps).

The paper's figures (sec. V, one RTX 3090): value functions 1.17 h for 20,000 Dubins samples
(0.21 s each) and 16.3 h for 16,000 double-integrator samples (3.67 s each); training 0.5 h for
100 epochs of 20,000 samples (18 s per epoch, 14.4 ms per step of 16).

Compile time is reported apart and not counted in the per-sample figures (a datagen worker
compiles once and solves thousands of costmaps).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))

PAPER_RTX3090 = {
    "dubins_seconds_per_sample_single": 1.17 * 3600 / 20_000,
    "dubins_seconds_per_sample_batched": 1.17 * 3600 / 20_000,
    "double_integrator_seconds_per_sample": 16.3 * 3600 / 16_000,
    "train_seconds_per_step": 0.5 * 3600 / 100 / 1250,
    "train_seconds_per_epoch_20000": 0.5 * 3600 / 100,
}
UNITS = {
    "dubins_seconds_per_sample_single": "s/sample",
    "dubins_seconds_per_sample_batched": "s/sample",
    "double_integrator_seconds_per_sample": "s/sample",
    "train_seconds_per_step": "s/step",
    "train_seconds_per_epoch_20000": "s/epoch",
}
SECTIONS = ("dubins", "double_integrator", "training")
# Seconds each section may run on the accelerator; together within the 8-minute budget.
SECTION_LIMITS = {"dubins": 200, "double_integrator": 160, "training": 100}


# --- sizes ------------------------------------------------------------------------------------


# tiny: the whole run in well under a minute on one core
CPU_SIZES: dict[str, dict[str, Any]] = {
    "dubins": {"shape": (24, 24, 12), "resolution": 0.25, "patch": (8, 8), "costmaps": 1, "batch": 2, "max_time": 3.0},
    "double_integrator": {"shape": (12, 12, 5, 5), "resolution": 0.5, "patch": (4, 4), "max_time": 2.0,
                          "position_boundary": "along_failure"},
    "training": {"cells": 24, "patch": (8, 8), "headings": 12, "batch": 4, "steps": 3, "warmup": 1},
}  # fmt: skip
# the paper's grids and training size
PAPER_SIZES: dict[str, dict[str, Any]] = {
    "dubins": {"shape": (100, 100, 30), "resolution": 0.06, "patch": (16, 16), "costmaps": 4, "batch": 8,
               "max_time": 20.0},
    # the edges of specs/double_integrator_forest_paper.yaml: under hj's extrapolation this grid never settles
    "double_integrator": {"shape": (80, 80, 20, 20), "resolution": 0.075, "patch": (16, 16), "max_time": 20.0,
                          "position_boundary": "along_failure"},
    "training": {"cells": 100, "patch": (16, 16), "headings": 30, "batch": 16, "steps": 50, "warmup": 5},
}  # fmt: skip


def sizes(cpu: bool) -> dict[str, Any]:
    return CPU_SIZES if cpu else PAPER_SIZES


# --- sections (each runs in its own process) ----------------------------------------------------


def host_peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def jax_device_peak_mib() -> float | None:
    import jax

    stats = jax.local_devices()[0].memory_stats() or {}
    peak = stats.get("peak_bytes_in_use")
    return None if peak is None else peak / 2**20


def jax_device(cpu: bool) -> str:
    import jax

    backend = jax.default_backend()
    if not cpu and backend != "gpu":
        raise SystemExit(
            f"JAX runs on {backend!r}, not a GPU: install jax's CUDA wheels (docs/operations.md, "
            "'Solving and training on a GPU') or pass --cpu"
        )
    return f"{backend}: {jax.local_devices()[0].device_kind}"


def augmented_samples(solver: Any, dynamics: Any, occupancy: Any, resolution: float, plan: Any) -> tuple[int, list]:
    """Every augmented sample of one costmap: the plan's solves, the rest by exact transforms.
    Returns the number of samples and the solves' results."""
    from orncbf.sdf import signed_distance
    from orncbf.symmetry import transform_costmap, transform_values

    solved = {
        element: solver.solve(signed_distance(transform_costmap(occupancy, element), resolution))
        for element in sorted({step.solve_element for step in plan})
    }
    samples = [
        transform_values(dynamics, solver.grid, solved[step.solve_element].value, step.derive_with) for step in plan
    ]
    return len(samples), list(solved.values())


@dataclass(frozen=True)
class CompiledSolver:
    """One dynamics' solver set up for a section, its compile timed apart from the solves."""

    device: str
    dynamics: Any
    grid: Any
    plan: Any  # the augmentation plan: which transforms are solved, which derived
    occupancies: list[Any]
    solver: Any
    compile_seconds: float


def compiled_solver(name: str, size: dict[str, Any], costmaps: int, cpu: bool) -> CompiledSolver:
    """`name`'s grid and augmentation plan, `costmaps` sampled costmaps, and a solver compiled on
    a free grid (it converges in one window, so the time taken is the compile's)."""
    import numpy as np
    from solve_throughput import sample_costmaps

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings
    from orncbf.symmetry import augmentation_plan

    device = jax_device(cpu)
    dynamics = make_dynamics(name)
    grid = StateGrid.for_costmap(dynamics, size["shape"], size["resolution"])
    plan = augmentation_plan(dynamics, grid)
    occupancies = sample_costmaps(name, costmaps, size["shape"][0], size["resolution"], seed=0)
    began = time.perf_counter()
    edges = size.get("position_boundary", "away_from_zero")
    settings = SolverSettings(patch=size["patch"], max_time=size["max_time"], position_boundary=edges)
    solver = ReachabilitySolver(dynamics, grid, settings)
    solver.solve(np.full(size["shape"][:2], 1.0, dtype=np.float32))
    return CompiledSolver(device, dynamics, grid, plan, occupancies, solver, time.perf_counter() - began)


def dubins_section(cpu: bool) -> dict[str, Any]:
    import numpy as np

    from orncbf.sdf import signed_distance
    from orncbf.symmetry import transform_costmap, transform_values

    size = sizes(cpu)["dubins"]
    bench = compiled_solver("dubins_car", size, max(size["costmaps"], size["batch"]), cpu)
    dynamics, grid, plan, occupancies, solver = bench.dynamics, bench.grid, bench.plan, bench.occupancies, bench.solver
    elements = sorted({step.solve_element for step in plan})
    free = np.full(size["shape"][:2], 1.0, dtype=np.float32)
    compile_single = bench.compile_seconds

    began = time.perf_counter()
    samples, singles = 0, []
    for occupancy in occupancies[: size["costmaps"]]:
        made, results = augmented_samples(solver, dynamics, occupancy, size["resolution"], plan)
        samples, singles = samples + made, singles + results
    single = (time.perf_counter() - began) / samples

    # One solve_batch over every solve of `batch` costmaps, then the exact transforms.
    began = time.perf_counter()
    solver.solve_batch(np.broadcast_to(free, (len(occupancies) * len(elements), *free.shape)))  # compiles
    compile_batch = time.perf_counter() - began
    began = time.perf_counter()
    sdfs = np.stack(
        [signed_distance(transform_costmap(o, e), size["resolution"]) for o in occupancies for e in elements]
    )
    results = solver.solve_batch(sdfs)
    batched_samples = 0
    for k in range(len(occupancies)):
        solved = {e: results[k * len(elements) + j].value for j, e in enumerate(elements)}
        batched_samples += len([transform_values(dynamics, grid, solved[s.solve_element], s.derive_with) for s in plan])
    batched = (time.perf_counter() - began) / batched_samples
    return {
        "device": bench.device,
        "dubins_grid": list(size["shape"]),
        "dubins_compile_seconds": compile_single,
        "dubins_batch_compile_seconds": compile_batch,
        "dubins_seconds_per_sample_single": single,
        "dubins_seconds_per_sample_batched": batched,
        "dubins_batch_solves": len(sdfs),
        "dubins_all_converged": all(r.converged for r in singles + results),
        "dubins_max_horizon_seconds": max(-r.final_time for r in singles),
        "dubins_host_peak_mib": host_peak_mib(),
        "dubins_device_peak_mib": jax_device_peak_mib(),
    }


def double_integrator_section(cpu: bool) -> dict[str, Any]:
    size = sizes(cpu)["double_integrator"]
    bench = compiled_solver("double_integrator_2d", size, 1, cpu)
    device, plan, compile_seconds = bench.device, bench.plan, bench.compile_seconds
    began = time.perf_counter()
    samples, (result, *_) = augmented_samples(
        bench.solver, bench.dynamics, bench.occupancies[0], size["resolution"], plan
    )
    per_sample = (time.perf_counter() - began) / samples
    return {
        "device": device,
        "double_integrator_grid": list(size["shape"]),
        "double_integrator_position_boundary": size["position_boundary"],
        "double_integrator_compile_seconds": compile_seconds,
        "double_integrator_seconds_per_costmap": result.seconds,
        "double_integrator_solves_per_8_samples": len({s.solve_element for s in plan}),
        "double_integrator_seconds_per_sample": per_sample,
        "double_integrator_converged": result.converged,
        "double_integrator_horizon_seconds": -result.final_time,
        "double_integrator_host_peak_mib": host_peak_mib(),
        "double_integrator_device_peak_mib": jax_device_peak_mib(),
    }


def training_section(cpu: bool) -> dict[str, Any]:
    import numpy as np
    import torch

    from orncbf.dynamics import DubinsCar
    from orncbf.grid import StateGrid, central_patch_slices
    from orncbf.losses import make_loss
    from orncbf.model import CBFModel, MainNetworkSpec, ModelConfig
    from orncbf.sdf import signed_distance

    size = sizes(cpu)["training"]
    if not cpu and not torch.cuda.is_available():
        raise SystemExit("torch has no CUDA device: install a CUDA build of torch (docs/operations.md) or pass --cpu")
    device = torch.device("cpu" if cpu else "cuda")
    resolution = 6.0 / size["cells"]
    grid = StateGrid.for_costmap(DubinsCar(), (size["cells"], size["cells"], size["headings"]), resolution)
    rng = np.random.default_rng(0)
    occupancy = rng.uniform(size=(size["batch"], size["cells"], size["cells"])) < 0.02
    sdf = torch.tensor(np.stack([signed_distance(o, resolution) for o in occupancy]), device=device)
    patch_states = grid.states(central_patch_slices(grid.shape, size["patch"])).reshape(1, -1, 3)
    states = torch.tensor(patch_states, dtype=torch.float32, device=device).expand(size["batch"], -1, -1)
    origin = torch.tensor([-3.0, -3.0], device=device)
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", MainNetworkSpec.for_state_grid(grid, size["patch"]))).to(device)
    target = torch.randn(size["batch"], states.shape[1], device=device) * 0.3
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss = make_loss("rwmse")
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats()
    spent = []
    for k in range(size["warmup"] + size["steps"]):
        began = time.perf_counter()
        value = loss(model(sdf, states, origin, resolution), target)
        optimizer.zero_grad(set_to_none=True)
        value.backward()
        optimizer.step()
        if device.type == "cuda":
            torch.cuda.synchronize()
        if k >= size["warmup"]:
            spent.append(time.perf_counter() - began)
    per_step = float(np.median(spent))
    name = torch.cuda.get_device_name() if device.type == "cuda" else "cpu"
    return {
        "torch_device": f"{device.type}: {name}",
        "train_batch": size["batch"],
        "train_points_per_sample": int(states.shape[1]),
        "train_steps_timed": len(spent),
        "train_seconds_per_step": per_step,
        "train_seconds_per_epoch_20000": per_step * 20_000 / size["batch"],
        "train_host_peak_mib": host_peak_mib(),
        "train_device_peak_mib": torch.cuda.max_memory_allocated() / 2**20 if device.type == "cuda" else None,
    }


RUNNERS = {"dubins": dubins_section, "double_integrator": double_integrator_section, "training": training_section}


# --- the driver ---------------------------------------------------------------------------------


def run_section(name: str, cpu: bool, limit: float) -> dict[str, Any]:
    command = [sys.executable, __file__, "--section", name, *(["--cpu"] if cpu else [])]
    env = {**os.environ, **({"JAX_PLATFORMS": "cpu", "CUDA_VISIBLE_DEVICES": ""} if cpu else {})}
    began = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=limit, env=env, cwd=REPO)
    except subprocess.TimeoutExpired:
        return {f"{name}_error": f"timed out after {limit:.0f} s"}
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
        return {f"{name}_error": f"exit {done.returncode}: {' | '.join(tail)}"}
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    figures[f"{name}_section_seconds"] = time.perf_counter() - began
    return figures


def print_figures(figures: dict[str, Any]) -> None:
    print(f"{'figure':44s} {'measured':>12s} {'paper RTX 3090':>15s}  unit")
    for key, value in figures.items():
        paper = PAPER_RTX3090.get(key)
        shown = f"{value:12.4g}" if isinstance(value, float) else f"{value!s:>12s}"
        comparable = paper is not None and isinstance(value, float) and value > 0
        ratio = f"   ({paper / value:.2f}× the paper's rate)" if comparable else ""
        print(f"{key:44s} {shown} {'' if paper is None else f'{paper:15.4g}':>15s}  {UNITS.get(key, '')}{ratio}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cpu", action="store_true", help="tiny grids and few steps on the CPU (the test suite's run)")
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--json", type=Path, help="also write every figure here")
    parser.add_argument("--section", choices=SECTIONS, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.section:
        print(json.dumps(RUNNERS[args.section](args.cpu)))
        return 0

    began = time.perf_counter()
    print(f"# orncbf device run ({'--cpu quick mode' if args.cpu else 'accelerator'}), load {os.getloadavg()}")
    figures: dict[str, Any] = {}
    for name in args.sections:
        figures.update(run_section(name, args.cpu, SECTION_LIMITS[name] * (3 if args.cpu else 1)))
    figures["total_seconds"] = time.perf_counter() - began
    print_figures(figures)
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    failed = [key for key in figures if key.endswith("_error")]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
