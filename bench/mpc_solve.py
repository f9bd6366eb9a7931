"""MPC replans side by side: solver presets (`orncbf.evaluation.mpc_solver`) over the same recorded
closed loops, then (optionally) in closed loop, beside the learned filter's 200 Hz tick.

    OMP_NUM_THREADS=1 nice -n 5 python bench/mpc_solve.py --scenarios 3 --seconds 20 --closed-loop 3

1. Record: per planner and horizon, the `reference` preset drives the Dubins car (no filter) for
   the first `--seconds` of the first `--scenarios` warehouse scenarios of
   `specs/evaluate/ground_robot_mpc_sweep.yaml`; every replan's observation, state, goal and
   time is kept (`--record FILE` caches them between invocations).
2. Replay: each preset replans that same sequence, warm-starting from its own plans and falling
   back on its own failures; the presets take turns run by run, so they share the machine's load.
   Per (planner, N, preset): CPU ms per replan (mean, p99; `time.process_time`, one thread),
   share over the 50 ms budget, fallbacks (of them screened before IPOPT), and plan quality: the
   mean cost of the plans against the reference's on the replans both solved, and the worst
   obstacle constraint of any plan (d̂ ≥ margin, or the DCBF condition), d̂ by numpy's bilinear
   field rather than the CasADi interpolant that was optimised.
3. `--closed-loop K`: each preset drives the car on the first K scenarios for the spec's time
   limit: outcomes, fallbacks and CPU per run.
4. `--checkpoint`: that filter's tick over the SDF-MPC u_ref, as `bench/evaluation_filters.py`.

Prints markdown tables and the load average before and after (CPU time on a loaded machine is
inflated by the contention, though far less than wall time).
"""

from __future__ import annotations

import argparse
import os
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from orncbf.evaluation import Evaluation, LearnedSource, NoFilter, build_scenario
from orncbf.evaluation.methods import build_planner
from orncbf.evaluation.mpc_solver import PRESETS, SolverOptions
from orncbf.evaluation.sdf_filters import observed_sdf
from orncbf.evaluation.sdf_mpc import SCREENED, SDFMPC, Plan
from orncbf.sim import Observation, Scenario, sensor_heading, simulate
from schemas.evaluation import EvaluationSpec, parse_evaluation_spec
from schemas.spec_file import read_spec_file

BUDGET_MS = 50.0  # one replan of a 20 Hz planner
SPEC = Path("specs/evaluate/ground_robot_mpc_sweep.yaml")
Event = tuple[str, Any]  # ("observe", Observation) or ("replan", (state, goal, time))
Recording = dict[tuple[str, int], list[list[Event]]]  # (planner, N) -> one event list per scenario


def load(args: argparse.Namespace) -> tuple[EvaluationSpec, Evaluation, list[Scenario]]:
    data = read_spec_file(SPEC)
    data.update(sensor={**data["sensor"], "cells": 30, "resolution": 0.2}, filters=["sdf_mpc"])
    spec = parse_evaluation_spec(data)
    learned = {}
    if args.checkpoint is not None:
        from orncbf.evaluation.runner import describe_source

        source = LearnedSource(str(args.checkpoint))
        learned[describe_source(source).variant] = source
    evaluation = Evaluation(spec, learned, ["sdf_mpc", *learned])
    count = max(args.scenarios, args.closed_loop)
    return spec, evaluation, [build_scenario(spec, spec.sets[0], k, evaluation.dynamics) for k in range(count)]


def planner_for(evaluation: Evaluation, name: str, horizon: int, preset: str) -> SDFMPC:
    spec = evaluation.spec
    sensor = evaluation.plugins[evaluation.filter_names[0]].sensor
    planner = build_planner(name, evaluation.dynamics, sensor, spec.mpc, horizon, spec.control.rate_hz)
    settings = replace(planner.settings, solver=SolverOptions.preset(preset))
    return type(planner)(evaluation.dynamics, sensor.cells, sensor.resolution, settings, spec.control.rate_hz)


def drive(planner: SDFMPC, scenario: Scenario, evaluation: Evaluation, on_event: Callable[[Event], None]) -> str:
    """One closed loop of `planner` alone; every observation and replan goes to `on_event` first."""
    observe, replan = planner.observe, planner.replan

    def observed(observation: Observation) -> None:
        on_event(("observe", observation))
        observe(observation)

    def replanned(state: np.ndarray, goal: np.ndarray, now: float) -> Plan:
        on_event(("replan", (state.copy(), goal.copy(), now)))
        return replan(state, goal, now)

    planner.observe, planner.replan = observed, replanned  # type: ignore[method-assign]
    planner.reset()
    spec = evaluation.spec
    sensor = evaluation.plugins[evaluation.filter_names[0]].sensor
    dynamics = evaluation.dynamics
    try:
        trajectory = simulate(scenario, dynamics, planner, NoFilter(dynamics), sensor,
                              filter_rate=spec.control.rate_hz, sensor_rate=spec.sensor.rate_hz)  # fmt: skip
    finally:
        del planner.observe, planner.replan
    return trajectory.outcome


def record(evaluation: Evaluation, scenarios: Sequence[Scenario], keys: Sequence[tuple[str, int]]) -> Recording:
    recording: Recording = {}
    for name, horizon in keys:
        planner = planner_for(evaluation, name, horizon, "reference")
        runs = recording.setdefault((name, horizon), [])
        for scenario in scenarios:
            runs.append([])
            drive(planner, scenario, evaluation, runs[-1].append)
    return recording


def plan_cost(planner: SDFMPC, plan: Plan, goal: np.ndarray) -> float:
    s = planner.settings
    goal_term = np.sum((plan.states[1:, :2] - goal) ** 2)
    return float(s.goal_weight * goal_term + s.control_weight * np.sum(plan.controls**2))


def replay(planner: SDFMPC, events: Sequence[Event]) -> list[dict[str, Any]]:
    """Every replan of one recorded run through `planner`: CPU, success, cost, worst constraint."""
    planner.reset()
    rows = []
    for kind, payload in events:
        if kind == "observe":
            planner.observe(payload)
            field, frame = observed_sdf(payload), payload.centre
            continue
        state, goal, now = payload
        plan = planner.replan(state, goal, now)
        row = {"cpu": planner.solve_seconds[-1], "success": plan.success, "screened": plan.status == SCREENED}
        if plan.success:
            h, _ = field.value_and_gradient(plan.states[:, :2] - frame)
            row["cost"] = plan_cost(planner, plan, goal)
            row["constraint"] = float(np.min(planner.obstacle_constraints(list(h - planner.settings.margin))))
        rows.append(row)
    return rows


def replay_table(evaluation: Evaluation, recording: Recording, presets: Sequence[str]) -> list[str]:
    lines = [
        f"| planner | N | preset | replans | CPU ms mean | CPU ms p99 | over {BUDGET_MS:.0f} ms | fallbacks (screened) "
        "| cost vs reference | worst constraint (m) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (name, horizon), runs in recording.items():
        planners = {preset: planner_for(evaluation, name, horizon, preset) for preset in presets}
        rows: dict[str, list[dict[str, Any]]] = {preset: [] for preset in presets}
        for events in runs:  # the presets take turns, run by run
            for preset in presets:
                rows[preset].extend(replay(planners[preset], events))
        reference = rows[presets[0]]
        for preset in presets:
            mine = rows[preset]
            ms = np.array([r["cpu"] for r in mine]) * 1e3
            fallbacks = sum(not r["success"] for r in mine)
            screened = sum(r["screened"] for r in mine)
            paired = zip(reference, mine, strict=True)
            both = [(a["cost"], b["cost"]) for a, b in paired if a["success"] and b["success"]]
            ratio = np.mean([b for _, b in both]) / np.mean([a for a, _ in both]) if both else float("nan")
            worst = min((r["constraint"] for r in mine if r["success"]), default=float("nan"))
            lines.append(
                f"| {name} | {horizon} | {preset} | {len(ms)} | {ms.mean():.1f} | {np.percentile(ms, 99):.1f} | "
                f"{100 * np.mean(ms > BUDGET_MS):.0f}% | "
                f"{100 * fallbacks / len(ms):.1f}% ({100 * screened / len(ms):.1f}%) | "
                f"{ratio:.3f} on {len(both)} | {worst:.4f} |"
            )  # fmt: skip
    return lines


def closed_loop_table(evaluation: Evaluation, scenarios: Sequence[Scenario], keys: Sequence[tuple[str, int]],
                      presets: Sequence[str]) -> list[str]:  # fmt: skip
    lines = [
        "| planner | N | preset | runs | reached | collision | timeout | fallbacks | CPU s per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, horizon in keys:
        planners = {preset: planner_for(evaluation, name, horizon, preset) for preset in presets}
        outcomes: dict[str, list[str]] = {preset: [] for preset in presets}
        cpu = dict.fromkeys(presets, 0.0)
        replans, fallbacks = dict.fromkeys(presets, 0), dict.fromkeys(presets, 0)
        for scenario in scenarios:
            for preset in presets:
                started = time.process_time()
                outcomes[preset].append(drive(planners[preset], scenario, evaluation, lambda event: None))
                cpu[preset] += time.process_time() - started
                replans[preset] += len(planners[preset].solve_seconds)
                fallbacks[preset] += planners[preset].fallbacks
        for preset in presets:
            count = outcomes[preset].count
            lines.append(
                f"| {name} | {horizon} | {preset} | {len(scenarios)} | {count('reached')} | {count('collision')} | "
                f"{count('timeout')} | {100 * fallbacks[preset] / max(replans[preset], 1):.1f}% | "
                f"{cpu[preset] / len(scenarios):.1f} |"
            )
    return lines


def filter_tick(evaluation: Evaluation, scenario: Scenario, variant: str, ticks: int) -> str:
    plugin = evaluation.plugins[variant]
    planner = planner_for(evaluation, "sdf_mpc", 10, "fast")
    state = scenario.start.copy()
    state[0] += 2.0  # towards the first rack
    heading = sensor_heading(evaluation.dynamics, state, scenario.goal)
    observation = plugin.sensor.observe(scenario.world, state, heading)
    plugin.filter.observe(observation)
    planner.observe(observation)
    u_ref = planner(state, scenario.goal)
    rng = np.random.default_rng(0)
    seconds = []
    for _ in range(ticks):
        x = state.copy()
        x[:2] += rng.uniform(-0.3, 0.3, 2)
        started = time.perf_counter()
        plugin.filter(x, u_ref)
        seconds.append(time.perf_counter() - started)
    us = np.asarray(seconds) * 1e6
    p99 = np.percentile(us, 99)
    return f"{variant} tick over the SDF-MPC u_ref: {us.mean():.0f} µs mean, {p99:.0f} µs p99 (200 Hz: 5000 µs)"


def load_average() -> str:
    return "load average " + " ".join(f"{value:.1f}" for value in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--checkpoint", type=Path, help="an orn or on checkpoint: its filter's tick beside")
    parser.add_argument("--planners", default="sdf_mpc,dcbf_mpc")
    parser.add_argument("--horizons", default="5,10,15,20")
    parser.add_argument("--presets", default=",".join(PRESETS), help="the first is the cost reference")
    parser.add_argument("--scenarios", type=int, default=3, help="recorded scenarios (the replay)")
    parser.add_argument("--seconds", type=float, default=20.0, help="recorded closed-loop seconds per scenario")
    parser.add_argument("--record", type=Path, help="a cache of the recording: read if it exists, else written")
    parser.add_argument("--closed-loop", type=int, default=0, help="scenarios driven to the end by each preset")
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    presets = args.presets.split(",")
    keys = [(name, int(h)) for name in args.planners.split(",") for h in args.horizons.split(",")]
    print(f"start: {load_average()}")
    spec, evaluation, scenarios = load(args)
    if args.scenarios:
        if args.record is not None and args.record.exists():
            recording: Recording = pickle.loads(args.record.read_bytes())
        else:
            short = [replace(s, time_limit=args.seconds) for s in scenarios[: args.scenarios]]  # stop early
            recording = record(evaluation, short, keys)
            if args.record is not None:
                args.record.write_bytes(pickle.dumps(recording))
        print(f"\nReplay of {args.scenarios} recorded runs per planner and N ({load_average()}):\n")
        print("\n".join(replay_table(evaluation, {k: v for k, v in recording.items() if k in keys}, presets)))
    if args.closed_loop:
        print(f"\nClosed loop, first {args.closed_loop} scenarios, {spec.time_limit:.0f} s limit ({load_average()}):\n")
        print("\n".join(closed_loop_table(evaluation, scenarios[: args.closed_loop], keys, presets)))
    for variant in evaluation.models:
        print("\n" + filter_tick(evaluation, scenarios[0], variant, args.ticks))
    print(f"\nend: {load_average()}")


if __name__ == "__main__":
    main()
