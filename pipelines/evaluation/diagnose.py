"""`orncbf diagnose RESULTS_DIR --checkpoint URI [--filter orn] --out DIR`: why each collision happened.

Reads an `orncbf evaluate` output (its results.json holds the spec and every run), re-simulates
each collision of one filter (runs are deterministic, so the replay is the run), and reads it
against the HJ oracle on the same observations (`orncbf.evaluation.diagnosis`). Writes
diagnosis.json (one record per collision, with the h / V series) and diagnosis.md (the table
of causes with counts), and prints the counts.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results", type=Path, help="an `orncbf evaluate --out` directory (with results.json)")
    parser.add_argument(
        "--checkpoint", action="append", default=[], metavar="URI", help="the checkpoint(s) the evaluation used"
    )
    parser.add_argument("--filter", default="orn", help="whose collisions to read (default: orn)")
    parser.add_argument("--limit", type=int, help="at most this many collisions (quick runs)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")


def run(args: argparse.Namespace) -> int:
    from orncbf.evaluation.diagnosis import CAUSES, cause_counts, diagnose
    from orncbf.evaluation.filters import METHODS, ORACLE
    from orncbf.evaluation.oracle import OracleCBF
    from orncbf.evaluation.runner import Evaluation
    from orncbf.evaluation.scenarios import build_scenario
    from orncbf.sim import simulate
    from pipelines.evaluation.cli import learned_sources
    from schemas.evaluation import parse_evaluation_spec

    method = METHODS.get(args.filter.split("@")[0])
    if method is not None and method.planner is not None:  # the replay drives the spec's nominal controller
        replayable = ", ".join(name for name, m in METHODS.items() if m.planner is None)
        raise ValueError(
            f"--filter {args.filter!r} runs over an MPC planner, which the diagnosis does not replay; "
            f"accepted: {replayable}"
        )
    path = args.results / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{str(args.results)!r} holds no results.json (an `orncbf evaluate --out` directory)")
    document = json.loads(path.read_text())
    spec = parse_evaluation_spec(document["spec"])
    collisions = [
        run for run in document["runs"] if run["filter"] == args.filter and run["record"]["outcome"] == "collision"
    ]
    if args.limit is not None:
        if args.limit < 1:
            raise ValueError(f"--limit must be >= 1, got {args.limit}")
        collisions = collisions[: args.limit]
    import torch

    from pipelines.datagen.worker_env import limit_jax_threads

    # The evaluation's workers run torch and XLA on one thread; so does the replay, or the
    # oracle's float reductions (and with them a chaotic trajectory) could come out otherwise.
    torch.set_num_threads(1)
    limit_jax_threads(1)
    sources = learned_sources(argparse.Namespace(checkpoint=args.checkpoint, server=[]))
    filters = [args.filter, ORACLE] if args.filter != ORACLE else [ORACLE]
    evaluation = Evaluation(spec, sources, filters=filters)
    oracle = evaluation.plugins[ORACLE].filter
    assert isinstance(oracle, OracleCBF)
    plugin = evaluation.plugins[args.filter]
    sets = {s.name: s for s in spec.sets}

    started = time.perf_counter()
    diagnoses = []
    replayed_otherwise: list[str] = []
    for run in collisions:
        scenario = build_scenario(spec, sets[run["set"]], run["index"], evaluation.dynamics)
        trajectory = simulate(
            scenario,
            evaluation.dynamics,
            evaluation.nominal,
            plugin.filter,
            plugin.sensor,
            filter_rate=spec.control.rate_hz,
            sensor_rate=spec.sensor.rate_hz,
            robot_radius=spec.robot_radius,
            keep_observations=True,
        )
        if trajectory.outcome != "collision":
            # a different checkpoint or margin, or float noise that a near-miss amplifies: say so, go on
            replayed_otherwise.append(f"{run['set']}/{run['index']} ({trajectory.outcome})")
            print(f"{run['set']}/{run['index']}: replayed as {trajectory.outcome}, not read", flush=True)
            continue
        diagnoses.append(
            diagnose(
                trajectory,
                scenario.world,
                oracle,
                set_name=run["set"],
                index=run["index"],
                filter_name=args.filter,
                dt=evaluation.dt,
                inflation=plugin.sensor.inflation,
            )
        )
        print(f"{run['set']}/{run['index']}: {diagnoses[-1].cause}", flush=True)
    counts = cause_counts(diagnoses)
    args.out.mkdir(parents=True, exist_ok=True)
    records = [{**d.summary(), "readings": [r.__dict__ for r in d.readings]} for d in diagnoses]
    body = {
        "results": str(path),
        "filter": args.filter,
        "counts": counts,
        "replayed_otherwise": replayed_otherwise,
        "collisions": records,
    }
    (args.out / "diagnosis.json").write_text(json.dumps(body, indent=1) + "\n")
    (args.out / "diagnosis.md").write_text(markdown(diagnoses, counts, CAUSES))
    print(json.dumps(counts), f"({len(diagnoses)} collisions in {time.perf_counter() - started:.0f} s)")
    return 0


def markdown(diagnoses: list[Any], counts: dict[str, int], causes: tuple[str, ...]) -> str:
    lines = ["| cause | collisions |", "|---|---|", *(f"| {c} | {counts[c]} |" for c in causes), ""]
    lines += [
        "| run | cause | collision s | obstacle visible since s | decided at s | obs. begun h < 0 | infeasible ticks "
        "| sensor-only cells near the hit |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for d in diagnoses:
        since = "–" if d.obstacle_visible_since is None else f"{d.obstacle_visible_since:.2f}"
        decided = "–" if d.decisive_time is None else f"{d.decisive_time:.2f}"
        lines.append(
            f"| {d.set}/{d.index} | {d.cause} | {d.collision_time:.2f} | {since} | {decided} "
            f"| {d.began_below_zero_observations} | {d.infeasible_ticks} | {d.sensor_only_cells} |"
        )
    return "\n".join(lines) + "\n"
