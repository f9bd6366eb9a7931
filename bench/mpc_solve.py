"""MPC solve time per planner and horizon against the 50 ms a 20 Hz replan allows, beside the
learned filter's 200 Hz tick (one core).

    OMP_NUM_THREADS=1 python bench/mpc_solve.py --checkpoint /work/runs/qs0/train/best

Each planner drives the Dubins car in closed loop (no filter) for the first `--seconds` of the
first `--scenarios` warehouse scenarios of `specs/evaluate/ground_robot.yaml`; every replan's
CPU time (all its IPOPT attempts, `orncbf.evaluation.sdf_mpc`) and wall time are kept. With a
checkpoint, its filter's tick is timed at states near the robot with the SDF-MPC's u_ref, as
`bench/evaluation_filters.py` does. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from orncbf.evaluation import Evaluation, LearnedSource, NoFilter, build_scenario
from orncbf.evaluation.methods import build_planner
from orncbf.evaluation.sdf_mpc import SDFMPC
from orncbf.sim import Scenario, sensor_heading, simulate
from schemas.base import read_spec_file
from schemas.evaluation import parse_evaluation_spec

BUDGET_MS = 50.0  # one replan of a 20 Hz planner


def replan_times(planner: SDFMPC, scenarios: list[Scenario], evaluation: Evaluation) -> tuple[list, list, int]:
    """CPU and wall seconds of every replan over the scenarios, and the fallbacks."""
    cpu, wall, fallbacks = [], [], 0
    solve = planner.solve

    def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
        started = time.perf_counter()
        plan = solve(*args, **kwargs)
        wall.append(time.perf_counter() - started)
        return plan

    planner.solve = timed  # type: ignore[method-assign]
    for scenario in scenarios:
        planner.reset()
        plugin = evaluation.plugins["none"]
        simulate(scenario, evaluation.dynamics, planner, NoFilter(evaluation.dynamics), plugin.sensor,
                 filter_rate=evaluation.spec.control.rate_hz, sensor_rate=evaluation.spec.sensor.rate_hz)  # fmt: skip
        cpu.extend(planner.solve_seconds)
        fallbacks += planner.fallbacks
    return cpu, wall, fallbacks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--checkpoint", type=Path, help="an orn or on checkpoint: its filter's tick beside")
    parser.add_argument("--horizons", default="5,10,15,20")
    parser.add_argument("--scenarios", type=int, default=2)
    parser.add_argument("--seconds", type=float, default=4.0, help="closed-loop seconds per scenario")
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    data = read_spec_file("specs/evaluate/ground_robot.yaml")
    data.update(time_limit=args.seconds, sensor={**data["sensor"], "cells": 30, "resolution": 0.2})
    spec = parse_evaluation_spec(data)
    learned = {}
    if args.checkpoint is not None:
        from orncbf.evaluation.runner import describe_source

        source = LearnedSource(str(args.checkpoint))
        learned[describe_source(source).variant] = source
    evaluation = Evaluation(spec, learned, ["none", *learned])
    scenarios = [build_scenario(spec, spec.sets[0], k, evaluation.dynamics) for k in range(args.scenarios)]
    sensor = evaluation.plugins["none"].sensor
    print(f"| method | N | replans | CPU ms mean | CPU ms p99 | wall ms mean | over {BUDGET_MS:.0f} ms | fallbacks |")
    print("|---|---|---|---|---|---|---|---|")
    for name in ("sdf_mpc", "dcbf_mpc"):
        for horizon in (int(h) for h in args.horizons.split(",")):
            planner = build_planner(name, evaluation.dynamics, sensor, spec.mpc, horizon, spec.control.rate_hz)
            cpu, wall, fallbacks = replan_times(planner, scenarios, evaluation)
            ms = np.asarray(cpu) * 1e3
            print(f"| {name} | {horizon} | {len(ms)} | {ms.mean():.1f} | {np.percentile(ms, 99):.1f} | "
                  f"{np.mean(wall) * 1e3:.1f} | {100 * np.mean(ms > BUDGET_MS):.0f}% | "
                  f"{100 * fallbacks / len(ms):.0f}% |")  # fmt: skip
    for variant in learned:
        plugin = evaluation.plugins[variant]
        planner = build_planner("sdf_mpc", evaluation.dynamics, sensor, spec.mpc, 10, spec.control.rate_hz)
        scenario = scenarios[0]
        state = scenario.start.copy()
        state[0] += 2.0  # towards the first rack
        heading = sensor_heading(evaluation.dynamics, state, scenario.goal)
        observation = plugin.sensor.observe(scenario.world, state, heading)
        plugin.filter.observe(observation)
        planner.observe(observation)
        u_ref = planner(state, scenario.goal)
        rng = np.random.default_rng(0)
        ticks = []
        for _ in range(args.ticks):
            x = state.copy()
            x[:2] += rng.uniform(-0.3, 0.3, 2)
            started = time.perf_counter()
            plugin.filter(x, u_ref)
            ticks.append(time.perf_counter() - started)
        us = np.asarray(ticks) * 1e6
        p99 = np.percentile(us, 99)
        print(f"\n{variant} tick over the SDF-MPC u_ref: {us.mean():.0f} µs mean, {p99:.0f} µs p99 (200 Hz: 5000 µs)")


if __name__ == "__main__":
    main()
