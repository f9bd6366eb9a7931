"""CPU time per HJ time step on a paper grid: this checkout's integrator against another's.

    taskset -c 1 python bench/solve_step.py --dynamics double_integrator_2d --against /path/to/main

A step is one TVD-RK3 step of `orncbf.hj_integrator` (three Lax-Friedrichs stages and the
min with F) on the whole grid, from a random V; what a solve does a few hundred times. Variants:
this checkout with each `SolverSettings.upwind`, and with --against the orncbf of another
checkout (e.g. main: the code before a change), in a subprocess, timed in turns with this one
(rounds alternate) so that both see the same load. CPU seconds (process time) per step, median
over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

PAPER = {"dubins_car": ((100, 100, 30), 0.06), "double_integrator_2d": ((80, 80, 20, 20), 0.075)}


def step_timer(dynamics_name: str, upwind: str | None) -> Any:
    """A function timing `steps` steps (CPU s per step), compiled; upwind None: the checkout's default."""
    import jax
    import jax.numpy as jnp

    from orncbf.dynamics import make_dynamics
    from orncbf.grid import StateGrid
    from orncbf.hj_integrator import FusedLaxFriedrichs
    from orncbf.solver_settings import SolverSettings

    shape, resolution = PAPER[dynamics_name]
    dynamics = make_dynamics(dynamics_name)
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    settings = SolverSettings() if upwind is None else SolverSettings(upwind=upwind)  # type: ignore[arg-type]
    extra = () if upwind is None else (upwind,)
    integrator = FusedLaxFriedrichs(dynamics, grid, settings.to_hj(), settings.cfl, *extra)
    advance = jax.jit(integrator.advance())
    values = jnp.asarray(np.random.default_rng(0).normal(size=shape).astype(np.float32) * 0.1)
    advance(values, values, jnp.int32(1)).block_until_ready()  # compiles

    def timed(steps: int) -> float:
        began = time.process_time()
        advance(values, values, jnp.int32(steps)).block_until_ready()
        return (time.process_time() - began) / steps

    return timed


def serve(dynamics_name: str) -> None:
    """The --against subprocess: one line per request ('<steps>' in, CPU s per step out)."""
    timed = step_timer(dynamics_name, None)
    print("ready", flush=True)
    for line in sys.stdin:
        print(timed(int(line)), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dynamics", default="dubins_car", choices=sorted(PAPER))
    parser.add_argument("--steps", type=int, default=None, help="steps per timing (default: 20 Dubins, 3 DI)")
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--against", help="also time the integrator of this checkout, in a subprocess")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        serve(args.dynamics)
        return 0
    steps = args.steps or (20 if args.dynamics == "dubins_car" else 3)
    timers = {upwind: step_timer(args.dynamics, upwind) for upwind in ("orncbf", "hj_reachability")}
    other = None
    if args.against:
        env = {**os.environ, "PYTHONPATH": str(Path(args.against).resolve())}
        command = [sys.executable, __file__, "--serve", "--dynamics", args.dynamics]
        other = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
        assert other.stdin is not None and other.stdout is not None
        assert other.stdout.readline().strip() == "ready"

        def against(count: int) -> float:
            assert other is not None and other.stdin is not None and other.stdout is not None
            other.stdin.write(f"{count}\n")
            other.stdin.flush()
            return float(other.stdout.readline())

        timers["against"] = against
    load_before = os.getloadavg()
    seconds: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(args.rounds):
        for name, timed in timers.items():
            seconds[name].append(timed(steps))
    if other is not None:
        assert other.stdin is not None
        other.stdin.close()
        other.wait()
    figures: dict[str, Any] = {
        "dynamics": args.dynamics,
        "grid": list(PAPER[args.dynamics][0]),
        "steps_per_timing": steps,
        "rounds": args.rounds,
        "load_before": load_before,
        "load_after": os.getloadavg(),
        **{f"{name}_cpu_ms_per_step": 1000 * float(np.median(s)) for name, s in seconds.items()},
        **{f"{name}_cpu_ms_per_step_all": [1000 * x for x in s] for name, s in seconds.items()},
    }
    for name in timers:
        if name != "orncbf":
            figures[f"{name}_over_orncbf"] = float(np.median(seconds[name]) / np.median(seconds["orncbf"]))
    for key, value in figures.items():
        print(f"{key:36s} {value:.4g}" if isinstance(value, float) else f"{key:36s} {value}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
