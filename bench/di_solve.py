"""One double-integrator solve on the paper grid (80×80×20×20 at 0.075 m), window by window.

    taskset -c 1 nice -n 5 python bench/di_solve.py --against CHECKOUT [--costmaps 1] [--horizon 15]

Section `steps`: CPU and wall ms per TVD-RK3 step on the forest costmap's F, for this checkout and
(with --against) the orncbf of another checkout (e.g. main, the code before), each with one and two
XLA threads: one worker process per (code, cores), its affinity set before JAX starts (XLA sizes its
thread pool by it), all timed in alternating rounds so that they see the same load.

Section `solve`: per forest costmap and per `SolverSettings.position_boundary`, the march from V = F
in windows of 0.5 s up to --horizon, printing each window's max |ΔV| on the 16×16 patch and on the
whole grid (and within 4 nodes of a positional edge); where the default criterion (patch |ΔV| < 1e-3)
stops, its steps, CPU and wall seconds and the patch's distance to the patch at the horizon (the
long reference) and to the other boundary's. With --against, the other checkout's default solve of
the same costmap (`ReachabilitySolver.solve`, in a subprocess) beside it: its steps and the max
difference of its patch from this checkout's at the same stop.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

SHAPE, RESOLUTION = (80, 80, 20, 20), 0.075
BOUNDARIES = ("away_from_zero", "constant", "along_failure")


def forest_sdfs(count: int) -> list[np.ndarray]:
    from solve_throughput import sample_costmaps

    from orncbf.sdf import signed_distance

    return [signed_distance(o, RESOLUTION) for o in sample_costmaps("double_integrator_2d", count, 80, RESOLUTION, 0)]


def step_worker(cores: int) -> None:
    """A `steps` worker: '<steps>' in, 'CPU-s wall-s' per step out; pinned before JAX starts."""
    os.sched_setaffinity(0, list(range(os.cpu_count() or 1))[-cores:])
    import jax
    import jax.numpy as jnp

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings

    dynamics = make_dynamics("double_integrator_2d")
    solver = ReachabilitySolver(dynamics, StateGrid.for_costmap(dynamics, SHAPE, RESOLUTION), SolverSettings())
    failure = jnp.asarray(solver.failure_function(forest_sdfs(1)[0]))
    advance = jax.jit(solver.integrator.advance())
    advance(failure, failure, jnp.int32(1)).block_until_ready()  # compiles
    print("ready", flush=True)
    for line in sys.stdin:
        steps = int(line)
        cpu, wall = time.process_time(), time.perf_counter()
        advance(failure, failure, jnp.int32(steps)).block_until_ready()
        print((time.process_time() - cpu) / steps, (time.perf_counter() - wall) / steps, flush=True)


def steps_section(against: str | None, steps: int, rounds: int) -> dict[str, Any]:
    codes = {"now": str(Path(__file__).resolve().parents[1]), **({"before": against} if against else {})}
    workers = {}
    for code, checkout in codes.items():
        for cores in (1, 2):
            env = {**os.environ, "PYTHONPATH": str(Path(checkout).resolve())}
            command = [sys.executable, __file__, "--step-worker", str(cores)]
            worker = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
            assert worker.stdout is not None and worker.stdout.readline().strip() == "ready"
            workers[f"{code}_{cores}_thread{'s' if cores > 1 else ''}"] = worker
    timings: dict[str, list[tuple[float, float]]] = {name: [] for name in workers}
    load = [os.getloadavg()[0]]
    for _ in range(rounds):
        for name, worker in workers.items():
            assert worker.stdin is not None and worker.stdout is not None
            worker.stdin.write(f"{steps}\n")
            worker.stdin.flush()
            cpu, wall = (float(x) for x in worker.stdout.readline().split())
            timings[name].append((cpu, wall))
    load.append(os.getloadavg()[0])
    for worker in workers.values():
        assert worker.stdin is not None
        worker.stdin.close()
        worker.wait()
    figures: dict[str, Any] = {"load": load, "steps_per_timing": steps, "rounds": rounds}
    for name, rows in timings.items():
        figures[f"{name}_cpu_ms_per_step"] = 1000 * float(np.median([r[0] for r in rows]))
        figures[f"{name}_wall_ms_per_step"] = 1000 * float(np.median([r[1] for r in rows]))
    return figures


def march(boundary: str, sdf: np.ndarray, horizon: float) -> dict[str, Any]:
    """Windows from V = F to `horizon`: the trace, and the default criterion's stop."""
    import jax
    import jax.numpy as jnp

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings

    dynamics = make_dynamics("double_integrator_2d")
    grid = StateGrid.for_costmap(dynamics, SHAPE, RESOLUTION)
    solver = ReachabilitySolver(dynamics, grid, SolverSettings(position_boundary=boundary, max_time=horizon))  # type: ignore[arg-type]
    advance, patch = jax.jit(solver.integrator.advance()), solver.patch_slices
    failure = jnp.asarray(solver.failure_function(sdf))
    advance(failure, failure, jnp.int32(1)).block_until_ready()  # compiles
    edge = np.minimum.outer(*(np.minimum(np.arange(n), n - 1 - np.arange(n)) for n in SHAPE[:2])) < 4
    values, steps, cpu, wall, stop, trace = failure, 0, 0.0, 0.0, None, []
    for count in solver._windows():  # the solver's own windows
        began_cpu, began_wall = time.process_time(), time.perf_counter()
        new_values = advance(values, failure, jnp.int32(count)).block_until_ready()
        cpu, wall = cpu + time.process_time() - began_cpu, wall + time.perf_counter() - began_wall
        change = np.abs(np.asarray(new_values) - np.asarray(values))
        values, steps = new_values, steps + count
        row = {
            "t": round(steps * solver.time_step, 2),
            "patch": float(change[patch].max()),
            "whole": float(change.max()),
            "edge_band": float(change[edge].max()),
            "min_value": float(jnp.min(values)),
        }
        trace.append(row)
        print(f"  {boundary} {json.dumps(row)}", flush=True)
        if stop is None and row["patch"] < solver.settings.tolerance:
            stop = {"steps": steps, "horizon": row["t"], "cpu_seconds": cpu, "wall_seconds": wall,
                    "patch": np.asarray(values)[patch]}  # fmt: skip
    return {"stop": stop, "trace": trace, "final_patch": np.asarray(values)[patch], "patch_slices": patch}


def before_solve(checkout: str, sdf: np.ndarray) -> dict[str, Any]:
    """The other checkout's default `solve` of this SDF, in a subprocess (only what every orncbf has)."""
    with tempfile.TemporaryDirectory() as scratch:
        inputs, outputs = Path(scratch) / "sdf.npy", Path(scratch) / "patch.npy"
        np.save(inputs, sdf)
        env = {**os.environ, "PYTHONPATH": str(Path(checkout).resolve())}
        command = [sys.executable, __file__, "--before-solve", str(inputs), str(outputs)]
        done = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
        entry = json.loads(done.stdout.strip().splitlines()[-1])
        entry["patch"] = np.load(outputs)
    return entry


def before_solve_worker(inputs: str, outputs: str) -> None:
    import jax.numpy as jnp

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.reachability import ReachabilitySolver, SolverSettings

    dynamics = make_dynamics("double_integrator_2d")
    solver = ReachabilitySolver(dynamics, StateGrid.for_costmap(dynamics, SHAPE, RESOLUTION), SolverSettings())
    solver.solve(np.ones(SHAPE[:2], dtype=np.float32))  # free space: one window, compiles
    jnp.zeros(()).block_until_ready()
    cpu, wall = time.process_time(), time.perf_counter()
    result = solver.solve(np.load(inputs))
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    np.save(outputs, result.value[solver.patch_slices])
    steps = round(-result.final_time / solver.time_step)
    print(json.dumps({"steps": steps, "horizon": -result.final_time, "cpu_seconds": cpu, "wall_seconds": wall}))


def solve_section(against: str | None, costmaps: int, horizon: float) -> list[dict[str, Any]]:
    rows = []
    for index, sdf in enumerate(forest_sdfs(costmaps)):
        marches = {boundary: march(boundary, sdf, horizon) for boundary in BOUNDARIES}
        row: dict[str, Any] = {"costmap": index}
        for boundary, done in marches.items():
            stop = done["stop"]
            row[boundary] = {
                "trace": done["trace"],
                "min_value_at_horizon": done["trace"][-1]["min_value"],
                "last_window_whole_delta": done["trace"][-1]["whole"],
                "last_window_patch_delta": done["trace"][-1]["patch"],
            }
            if stop is not None:
                error = np.abs(stop["patch"] - done["final_patch"])
                row[boundary].update({
                    **{k: stop[k] for k in ("steps", "horizon", "cpu_seconds", "wall_seconds")},
                    "stop_vs_horizon_max_patch_difference": float(error.max()),
                    "stop_vs_horizon_mean_patch_difference": float(error.mean()),
                })  # fmt: skip
        for boundary in BOUNDARIES[1:]:
            between = np.abs(marches[boundary]["final_patch"] - marches["away_from_zero"]["final_patch"])
            row[boundary]["vs_away_from_zero_at_horizon"] = {
                "max": float(between.max()),
                "mean": float(between.mean()),
                "fraction_over_1.7e-3": float((between > 1.7e-3).mean()),
            }
        if against:
            before = before_solve(against, sdf)
            same_stop = marches["away_from_zero"]["stop"]
            if same_stop is not None and same_stop["steps"] == before["steps"]:
                before["max_patch_difference_from_now"] = float(np.abs(before["patch"] - same_stop["patch"]).max())
            before.pop("patch")
            row["before"] = before
        print(json.dumps({k: v for k, v in row.items() if k != "trace"}, default=float), flush=True)
        rows.append(row)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sections", nargs="+", choices=("steps", "solve"), default=["steps", "solve"])
    parser.add_argument("--against", help="also time the orncbf of this checkout (e.g. main), in subprocesses")
    parser.add_argument("--costmaps", type=int, default=1)
    parser.add_argument("--horizon", type=float, default=15.0, help="the long reference's backward horizon (s)")
    parser.add_argument("--steps", type=int, default=3, help="steps per timing in `steps`")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--step-worker", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--before-solve", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if not (args.step_worker or args.before_solve):
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout's orncbf
    if args.step_worker:
        step_worker(args.step_worker)
        return 0
    if args.before_solve:
        before_solve_worker(*args.before_solve)
        return 0
    from solve_throughput import cpu_model

    figures: dict[str, Any] = {"machine": f"{cpu_model()}, {os.cpu_count()} cores", "load_before": os.getloadavg()}
    print(f"# {figures['machine']}, affinity {len(os.sched_getaffinity(0))}, load {figures['load_before']}")
    if "steps" in args.sections:
        figures["steps"] = steps_section(args.against, args.steps, args.rounds)
        for key, value in figures["steps"].items():
            print(f"{key:40s} {value:.4g}" if isinstance(value, float) else f"{key:40s} {value}", flush=True)
    if "solve" in args.sections:
        figures["solve"] = solve_section(args.against, args.costmaps, args.horizon)
    figures["load_after"] = os.getloadavg()
    figures["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"# load after {figures['load_after']}, peak RSS {figures['peak_rss_mib']:.0f} MiB")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
