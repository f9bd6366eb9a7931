"""`orncbf tune-ecbf SPEC --set in_domain --k0 0.5,1,2,4 --k1 1,2,3,4 --count 50 --out DIR`.

Runs the ECBF at every K = [k0, k1] of the grid on the first `count` scenarios of one set
(`orncbf.evaluation.tuning`), on Ray (one cluster for the whole grid) or in this process,
ranks the gains by collision rate, then success, and writes DIR/results.json (compact: the
ranking, each K's rates and per-scenario outcome letters) and DIR/results.md; the table is
printed too. The observation size comes from the spec's sensor, `--cells`/`--resolution`, or a
checkpoint's manifest (`--checkpoint`; only its observation is used).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from pipelines.evaluation import sweep_options
from pipelines.evaluation.cli import load_spec

ECBF = "ecbf"  # the filter whose gains are tuned


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="evaluation spec (.yaml, .yml or .json), e.g. specs/evaluate/*.yaml")
    parser.add_argument("--set", required=True, dest="set_name", help="the scenario set to tune on (e.g. in_domain)")
    parser.add_argument("--k0", required=True, help="comma-separated k0 values (the gain on h)")
    parser.add_argument("--k1", required=True, help="comma-separated k1 values (the gain on ḣ)")
    parser.add_argument("--count", type=int, help="the first this many scenarios of the set (default: all)")
    sweep_options.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from orncbf.evaluation.filters import FILTERS
    from orncbf.evaluation.metrics import summarise
    from orncbf.evaluation.tuning import (
        gain_grid,
        gain_row,
        outcome_letters,
        rank_gains,
        ranking_table,
        with_ecbf_gains,
    )
    from pipelines.evaluation.execute import Execution, execute
    from pipelines.evaluation.outputs import machine

    spec = load_spec(args.spec)
    ecbf = FILTERS[ECBF]
    if ecbf.robot is not None and spec.dynamics.name != ecbf.robot.name:
        raise ValueError(f"the ECBF is the double integrator's; spec {args.spec} simulates {spec.dynamics.name}")
    k0s = sweep_options.parse_list("--k0", args.k0, float, "0.5,1,2,4")
    k1s = sweep_options.parse_list("--k1", args.k1, float, "1,2,3,4")
    grid = gain_grid(k0s, k1s)
    spec, _ = sweep_options.resolved(spec, args, (ECBF,))
    specs = [(gains, with_ecbf_gains(spec, gains, args.set_name, args.count)) for gains in grid]
    execution = Execution(args.in_process, args.address, args.workers, progress=not args.no_progress)

    connected = False
    if not args.in_process:
        from pipelines.evaluation.ray_runner import connect

        connected = connect(args.address, args.workers)  # one cluster for the whole grid
    rows, started, workers = [], time.perf_counter(), 1
    try:
        for gains, spec_k in specs:
            label = f"K=[{gains[0]:g}, {gains[1]:g}]"
            results, _, workers = execute(spec_k, {}, (ECBF,), execution, description=label)
            records = [r["record"] for r in sorted(results, key=lambda r: r["index"])]
            rows.append(gain_row(gains, summarise(records), outcome_letters([r["outcome"] for r in records])))
    finally:
        if connected:
            import ray

            ray.shutdown()
    ranking = rank_gains(rows)
    best = ranking[0]
    scenario_set = specs[0][1].sets[0]
    document = {
        "spec": spec.name,
        "set": scenario_set.model_dump(mode="json"),
        "sensor": {"cells": spec.sensor.cells, "resolution": spec.sensor.resolution},
        "control": spec.control.model_dump(mode="json"),
        "stall": None if spec.stall is None else spec.stall.model_dump(mode="json"),
        "grid": {"k0": sorted({g[0] for g in grid}), "k1": sorted({g[1] for g in grid})},
        "ranked_by": ["collision rate", "success rate (descending)", "stalled rate", "k0", "k1"],
        "best": {"k0": best["k0"], "k1": best["k1"]},
        "ranking": ranking,
        "machine": {**machine(), "workers": workers, "load_average": list(os.getloadavg())},
        "wall_seconds": time.perf_counter() - started,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(document, indent=1, allow_nan=False) + "\n")
    table = ranking_table(ranking)
    header = f"# ECBF gains on {spec.name}/{scenario_set.name}: {scenario_set.count} scenarios"
    header += f", seed {scenario_set.seed}\n\n"
    (args.out / "results.md").write_text(header + table + f"\nBest: K = [{best['k0']:g}, {best['k1']:g}]\n")
    print(table, end="")
    print(f"best K = [{best['k0']:g}, {best['k1']:g}]; wrote {args.out / 'results.json'} and {args.out / 'results.md'}")
    return 0
