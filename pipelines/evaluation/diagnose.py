"""`orncbf diagnose RESULTS_DIR --checkpoint URI [--filter orn] --out DIR`: why each collision happened.

Reads an `orncbf evaluate` output (its results.json holds the spec and every run), re-simulates
each collision of one filter through the evaluation's own loop (`Evaluation.simulate`: the same
nominal controller or MPC planner at the run's horizon, the same margin δ and scenario seed), and
reads it against the HJ oracle on the same observations (`orncbf.evaluation.diagnosis`). `--filter`
names a method (`orn`, `orn+sdf_mpc`: every horizon of the sweep) or one run label
(`orn+sdf_mpc@N10`). Runs are deterministic, so the replay must be the run: every replay is checked
against its record (outcome, collision tick and time, least clearance, least h) before anything is read,
and one that differs is refused (a run over a planner is replayed up to three times first: its
replans have a CPU-time budget, the one clock in the loop). Writes diagnosis.json (one record per
collision, with the h / V series) and diagnosis.md (the table of causes with counts, per run label
where there are several), and prints the counts.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results", type=Path, help="an `orncbf evaluate --out` directory (with results.json)")
    parser.add_argument(
        "--checkpoint", action="append", default=[], metavar="URI", help="the checkpoint(s) the evaluation used"
    )
    parser.add_argument(
        "--filter", default="orn", help="whose collisions: a method or one run label (orn+sdf_mpc@N10); default orn"
    )
    parser.add_argument("--limit", type=int, help="at most this many collisions (quick runs)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")


def selects(name: str, label: str) -> bool:
    """Whether `--filter name` reads the runs labelled `label`: the label itself, or its method."""
    from orncbf.evaluation.methods import parse_label

    return label == name or parse_label(label)[0] == name


# What must come out of a replay as it was recorded: the run's end and two numbers of its whole path.
FINGERPRINT = ("outcome", "steps", "time_s", "min_clearance_m", "h_min")  # those a record holds
# Replays of a run over an MPC planner, at most: a replan that ran past its max_solve_s of CPU time
# fell back to the last plan, so on a busier machine a replay can take another path, and the next may not.
PLANNER_ATTEMPTS = 3


def differences(record: Mapping[str, Any], replayed: Mapping[str, Any]) -> list[str]:
    """The `FINGERPRINT` fields in which a replay's record differs from the recorded one."""
    return [key for key in FINGERPRINT if key in record and replayed[key] != record[key]]


def not_reproduced(run: Mapping[str, Any], replayed: Mapping[str, Any], attempts: int) -> str:
    """The one-line refusal of a run whose replays all differ from its record."""
    record = run["record"]
    return (
        f"{run['set']}/{run['index']} with {run['filter']} replayed as {replayed['outcome']} at "
        f"{replayed['time_s']:.3f} s ({attempts} replay{'s' * (attempts > 1)}), the evaluation recorded "
        f"{record['outcome']} at {record['time_s']:.3f} s ({', '.join(differences(record, replayed))} differ): not "
        "the same run, nothing diagnosed (give the evaluation's --checkpoint and code; over an MPC planner, a "
        "machine busier than the evaluation's can push replans past max_solve_s)"
    )


def run(args: argparse.Namespace) -> int:
    from orncbf.evaluation.diagnosis import CAUSES, cause_counts, diagnose
    from orncbf.evaluation.filters import FILTERS, METHODS, ORACLE
    from orncbf.evaluation.learned import learned_margin
    from orncbf.evaluation.methods import parse_label
    from orncbf.evaluation.metrics import run_record
    from orncbf.evaluation.oracle import OracleCBF
    from orncbf.evaluation.runner import Evaluation
    from orncbf.evaluation.scenarios import build_scenario
    from pipelines.evaluation.cli import learned_sources
    from schemas.evaluation import parse_evaluation_spec

    path = args.results / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{str(args.results)!r} holds no results.json (an `orncbf evaluate --out` directory)")
    if args.limit is not None and args.limit < 1:
        raise ValueError(f"--limit must be >= 1, got {args.limit}")
    document = json.loads(path.read_text())
    spec = parse_evaluation_spec(document["spec"])
    labels = [label for label in document["filters"] if selects(args.filter, label)]
    if not labels:
        held = ", ".join(document["filters"])
        raise ValueError(f"--filter {args.filter!r}: {str(path)!r} holds no runs of it (its filters: {held})")
    method = parse_label(labels[0])[0]
    collisions = [
        run
        for run in document["runs"]
        if selects(args.filter, run["filter"]) and run["record"]["outcome"] == "collision"
    ][: args.limit]
    horizons = tuple(sorted({h for r in collisions if (h := parse_label(r["filter"])[1]) is not None}))
    if horizons:  # build the planners of the horizons to replay only (each is its own CasADi NLP)
        spec = spec.model_copy(update={"mpc": spec.mpc.model_copy(update={"horizons": horizons})})
    import torch

    from pipelines.datagen.worker_env import limit_jax_threads

    # The evaluation's workers run torch and XLA on one thread; so does the replay, or the
    # oracle's float reductions (and with them a chaotic trajectory) could come out otherwise.
    torch.set_num_threads(1)
    limit_jax_threads(1)
    sources = learned_sources(argparse.Namespace(checkpoint=args.checkpoint, server=[]))
    started = time.perf_counter()
    evaluation = Evaluation(spec, sources, filters=[method, ORACLE] if method != ORACLE else [ORACLE])
    oracle = evaluation.plugins[ORACLE].filter
    assert isinstance(oracle, OracleCBF)
    sets = {s.name: s for s in spec.sets}
    kind = METHODS[method].filter  # the filter's h is h − δ of its model: the δ that `inside_margin` reads
    margin = learned_margin(spec, evaluation.models[kind]) if FILTERS[kind].learned else 0.0

    # Every replay first (seconds each), checked against its record, then the oracle (an HJ solve per observation).
    replays = []
    for run in collisions:
        planner = evaluation.plugins[run["filter"]].planner
        attempts = 1 if planner is None else PLANNER_ATTEMPTS  # without a planner the loop has no clock in it
        for attempt in range(1, attempts + 1):
            trajectory = evaluation.simulate(run["set"], run["index"], run["filter"], keep_observations=True)
            replayed = run_record(trajectory, evaluation.dt)
            if not differences(run["record"], replayed):
                break
            if attempt == attempts:
                raise ValueError(not_reproduced(run, replayed, attempts))
            print(f"{run['set']}/{run['index']} {run['filter']}: replay {attempt} took another path, again", flush=True)
        replays.append((run, trajectory, None if planner is None else list(planner.fallback_times)))
    print(f"{len(replays)} collisions replayed as recorded ({time.perf_counter() - started:.0f} s)", flush=True)

    diagnoses = []
    for run, trajectory, fallback_times in replays:
        plugin = evaluation.plugins[run["filter"]]
        diagnoses.append(
            diagnose(
                trajectory,
                build_scenario(spec, sets[run["set"]], run["index"], evaluation.dynamics).world,
                oracle,
                set_name=run["set"],
                index=run["index"],
                filter_name=run["filter"],
                dt=evaluation.dt,
                inflation=plugin.sensor.inflation,
                margin=margin,
                fallback_times=fallback_times,
            )
        )
        print(f"{run['set']}/{run['index']} {run['filter']}: {diagnoses[-1].cause}", flush=True)
    counts = cause_counts(diagnoses)
    by_label = {label: cause_counts([d for d in diagnoses if d.filter == label]) for label in labels}
    args.out.mkdir(parents=True, exist_ok=True)
    records = [{**d.summary(), "readings": [r.__dict__ for r in d.readings]} for d in diagnoses]
    body = {
        "results": str(path),
        "filter": args.filter,
        "margin": margin,
        "counts": counts,
        "counts_by_filter": by_label,
        "wall_seconds": time.perf_counter() - started,
        "collisions": records,
    }
    (args.out / "diagnosis.json").write_text(json.dumps(body, indent=1) + "\n")
    (args.out / "diagnosis.md").write_text(markdown(diagnoses, counts, by_label, CAUSES))
    print(json.dumps(counts), f"({len(diagnoses)} collisions in {time.perf_counter() - started:.0f} s)")
    return 0


def markdown(
    diagnoses: Sequence[Any],
    counts: Mapping[str, int],
    by_label: Mapping[str, Mapping[str, int]],
    causes: Sequence[str],
) -> str:
    """The cause table (one column per run label where there are several), then one row per collision."""
    columns = list(by_label) if len(by_label) > 1 else []
    lines = [
        "| cause | " + "".join(f"{label} | " for label in columns) + "collisions |",
        "|---|" + "---|" * (len(columns) + 1),
        *(f"| {c} | " + "".join(f"{by_label[label][c]} | " for label in columns) + f"{counts[c]} |" for c in causes),
        "",
    ]
    planner = any(d.planner_fallbacks is not None for d in diagnoses)
    lines += [
        "| run | filter | cause | collision s | obstacle visible since s | decided at s | obs. begun h < 0 "
        "| of them inside the margin | infeasible ticks | sensor-only cells near the hit |"
        + (" planner fallbacks |" if planner else ""),
        "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if planner else ""),
    ]
    for d in diagnoses:
        since = "–" if d.obstacle_visible_since is None else f"{d.obstacle_visible_since:.2f}"
        decided = "–" if d.decisive_time is None else f"{d.decisive_time:.2f}"
        lines.append(
            f"| {d.set}/{d.index} | {d.filter} | {d.cause} | {d.collision_time:.2f} | {since} | {decided} "
            f"| {d.began_below_zero_observations} | {d.inside_margin_observations} | {d.infeasible_ticks} "
            f"| {d.sensor_only_cells} |" + (f" {d.planner_fallbacks} |" if planner else "")
        )
    return "\n".join(lines) + "\n"
