"""CPU seconds per augmented sample of the paper Dubins solve, variants in alternating rounds.

    taskset -c 1 python bench/solve_samples.py --variant main=/path/to/main --variant now=. \\
        --variant now512=.:--xla_cpu_prefer_vector_width=512 --costmaps 3 --rounds 3

A variant is LABEL=CHECKOUT[:XLA_FLAGS]: a worker process with that checkout's orncbf (and those
XLA flags, which only take effect when a process starts). Each worker compiles its solver (a
free-space solve, timed apart), then, per request, makes all 8 augmented samples of one costmap
as `bench/solve_throughput.py` does (the augmentation plan's solves, their SDFs, the exact
transforms) and reports its CPU seconds (process time). Requests go costmap by costmap to one
worker after the other, every round in a new order, so that on a shared machine all variants see
the same load; the figure is the median over rounds of the CPU seconds of all costmaps / samples.
Each worker also solves each costmap to the tight reference (the same scheme to 1e-5 per 0.5 s
window, up to 30 s); every variant's patch is compared with every variant's reference.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

SHAPE, RESOLUTION = (100, 100, 30), 0.06


def worker(costmaps: int, scratch: Path) -> None:
    """One variant: 'samples <k>' → CPU/wall seconds of costmap k's 8 samples; 'reference <k>'."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from solve_throughput import sample_costmaps

    import orncbf
    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings
    from orncbf.sdf import signed_distance
    from orncbf.symmetry import augmentation_plan, transform_costmap, transform_values

    dynamics = make_dynamics("dubins_car")
    grid = StateGrid.for_costmap(dynamics, SHAPE, RESOLUTION)
    occupancies = sample_costmaps("dubins_car", costmaps, SHAPE[0], RESOLUTION, 0)
    plan = augmentation_plan(dynamics, grid)
    cpu = time.process_time()
    solver = ReachabilitySolver(dynamics, grid, SolverSettings())
    solver.solve(np.ones(SHAPE[:2], dtype=np.float32))  # compiles
    reference = ReachabilitySolver(dynamics, grid, SolverSettings(tolerance=1e-5, window=0.5, max_time=30.0))
    print(json.dumps({"orncbf": orncbf.__file__, "compile_cpu_seconds": time.process_time() - cpu}), flush=True)
    for line in sys.stdin:
        request, index = line.split()
        k = int(index)
        if request == "reference":
            result = reference.solve(signed_distance(occupancies[k], RESOLUTION))
            np.save(scratch / f"reference_{os.getpid()}_{k}.npy", result.value[solver.patch_slices])
            print(json.dumps({"converged": result.converged, "final_time": result.final_time}), flush=True)
            continue
        cpu, wall = time.process_time(), time.perf_counter()
        solved = {}
        for element in sorted({step.solve_element for step in plan}):
            sdf = signed_distance(transform_costmap(occupancies[k], element), RESOLUTION)
            solved[element] = solver.solve(sdf)
        augmented = [transform_values(dynamics, grid, solved[s.solve_element].value, s.derive_with) for s in plan]
        assert len(augmented) == 8
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        identity = next(r for e, r in solved.items() if e == plan[0].solve_element)
        np.save(scratch / f"patch_{os.getpid()}_{k}.npy", identity.value[solver.patch_slices])
        final_times = [round(r.final_time, 4) for r in solved.values()]
        print(json.dumps({"cpu_seconds": cpu, "wall_seconds": wall, "final_times": final_times}), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--variant", action="append", default=[], help="LABEL=CHECKOUT[:XLA_FLAGS]")
    parser.add_argument("--costmaps", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(int(args.worker[0]), Path(args.worker[1]))
        return 0
    if not args.variant:
        parser.error("--variant: give at least one LABEL=CHECKOUT[:XLA_FLAGS]")
    print(f"# load average before: {os.getloadavg()}, affinity {sorted(os.sched_getaffinity(0))}", flush=True)
    with tempfile.TemporaryDirectory() as scratch:
        workers: dict[str, Any] = {}
        for spec in args.variant:
            label, _, rest = spec.partition("=")
            checkout, _, flags = rest.partition(":")
            env = {**os.environ, "PYTHONPATH": str(Path(checkout).resolve()), "XLA_FLAGS": flags}
            command = [sys.executable, __file__, "--worker", str(args.costmaps), scratch]
            process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
            header = json.loads(process.stdout.readline())
            print(f"{label}: {header} XLA_FLAGS={flags!r}", flush=True)
            workers[label] = process

        def ask(label: str, request: str) -> dict[str, Any]:
            process = workers[label]
            process.stdin.write(request + "\n")
            process.stdin.flush()
            return json.loads(process.stdout.readline())

        def saved(label: str, kind: str, k: int) -> np.ndarray:
            return np.load(Path(scratch) / f"{kind}_{workers[label].pid}_{k}.npy")

        labels = list(workers)
        references = {label: [ask(label, f"reference {k}") for k in range(args.costmaps)] for label in labels}
        cpu: dict[str, list[float]] = {label: [] for label in labels}
        wall: dict[str, list[float]] = {label: [] for label in labels}
        final_times: dict[str, Any] = {}
        for round_number in range(args.rounds):
            order = labels[round_number % len(labels) :] + labels[: round_number % len(labels)]
            totals = {label: [0.0, 0.0] for label in labels}
            for k in range(args.costmaps):
                for label in order:
                    entry = ask(label, f"samples {k}")
                    totals[label][0] += entry["cpu_seconds"]
                    totals[label][1] += entry["wall_seconds"]
                    final_times.setdefault(label, {})[k] = entry["final_times"]
            for label in labels:
                cpu[label].append(totals[label][0] / (8 * args.costmaps))
                wall[label].append(totals[label][1] / (8 * args.costmaps))
            print(f"round {round_number}: " + ", ".join(f"{lb} {cpu[lb][-1]:.3f}" for lb in labels), flush=True)
        figures: dict[str, Any] = {"load_after": os.getloadavg(), "variants": {}}
        first = labels[0]
        for label in labels:
            errors = {
                f"vs_{other}_reference": max(
                    float(np.abs(saved(label, "patch", k) - saved(other, "reference", k)).max())
                    for k in range(args.costmaps)
                )
                for other in labels
            }
            figures["variants"][label] = {
                "cpu_seconds_per_augmented_sample_median": float(np.median(cpu[label])),
                "cpu_seconds_per_augmented_sample_rounds": cpu[label],
                "wall_seconds_per_augmented_sample_median": float(np.median(wall[label])),
                "over_first_cpu_per_round": [a / b for a, b in zip(cpu[first], cpu[label], strict=True)],
                "max_patch_error": errors,
                "final_times": final_times[label],
                "references": references[label],
            }
        for process in workers.values():
            process.stdin.close()
            process.wait()
    for label, entry in figures["variants"].items():
        print(f"{label}: {json.dumps(entry)}")
    print(f"# load average after: {figures['load_after']}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
