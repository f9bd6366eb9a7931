"""`orncbf datagen run|status|submit|check`: generate, watch and submit dataset jobs.

Exit codes: 0 done (run: the store is complete), 1 some shards failed (their errors are
in the store and in `status`), 2 a spec, store or argument problem found before any work.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from orncbf.store.owner_lock import STALE_AFTER_S
from pipelines.datagen.validation import load_spec, parse_spec
from schemas.datagen import JobSpec, JobSpecError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    commands = parser.add_subparsers(dest="datagen_command", required=True, metavar="ACTION")

    run = commands.add_parser("run", help="start or resume a job (skips completed shards)")
    _spec_arguments(run)
    _store_arguments(run)
    run.add_argument("--address", help="join this Ray cluster (e.g. auto, HOST:6379); default: an embedded one")
    run.add_argument("--workers", type=int, help="shards in flight at once (default: as many as the cluster fits)")
    run.add_argument("--in-process", action="store_true", help="no Ray: the single-process library loop")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    run.add_argument(
        "--stale-lock-after",
        type=float,
        default=STALE_AFTER_S,
        metavar="SECONDS",
        help=f"take over the store's owner lock after this long without a heartbeat (default {STALE_AFTER_S:g})",
    )
    run.add_argument(
        "--allow-version-change",
        action="store_true",
        help="resume a store written with other jax/jaxlib/hj_reachability versions (recorded in the store)",
    )

    status = commands.add_parser("status", help="print a store's progress as JSON")
    _store_arguments(status)
    status.add_argument(
        "--verify", action="store_true", help="also read every done shard back and check it (exit 1 if bad)"
    )

    submit = commands.add_parser("submit", help="submit the job to a Ray cluster through the Ray Jobs API")
    _spec_arguments(submit)
    _store_arguments(submit)
    submit.add_argument("--address", required=True, help="the cluster's dashboard, e.g. http://HEAD:8265")
    submit.add_argument("--workers", type=int, help="passed on to `orncbf datagen run` on the cluster")

    check = commands.add_parser("check", help="validate a spec; print its hash and dataset size")
    _spec_arguments(check)


def _spec_arguments(parser: argparse.ArgumentParser) -> None:
    given = parser.add_mutually_exclusive_group(required=True)
    given.add_argument("spec", nargs="?", help="job spec file (.yaml, .yml or .json)")
    given.add_argument("--spec-json", help="the job spec as inline JSON (what `submit` sends)")


def _store_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--store", required=True, help="dataset store: a local path or an fsspec URL (s3://...)")
    parser.add_argument(
        "--storage-options", type=_json_object, default=None, help="fsspec options as JSON, e.g. '{\"anon\": false}'"
    )


def _json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON ({error})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object, got {type(value).__name__}")
    return value


def spec_of(args: argparse.Namespace) -> JobSpec:
    if args.spec_json is not None:
        try:
            data = json.loads(args.spec_json)
        except json.JSONDecodeError as error:
            raise JobSpecError([f"not valid JSON: {error}"], source="--spec-json") from None
        if not isinstance(data, dict):
            raise JobSpecError(["the top level must be a mapping of fields"], source="--spec-json")
        return parse_spec(data, source="--spec-json")
    return load_spec(args.spec)


def run(args: argparse.Namespace) -> int:
    if args.datagen_command == "status":
        return _status(args)
    spec = spec_of(args)  # every spec problem, before any work
    if args.datagen_command == "check":
        return _check(spec)
    if args.datagen_command == "submit":
        from pipelines.datagen.submit import submit_job

        job_id = submit_job(spec, args.store, args.address, args.storage_options, args.workers)
        print(job_id)
        print(f"follow it: ray job logs --follow --address {args.address} {job_id}", file=sys.stderr)
        print(f"progress:  orncbf datagen status --store {args.store}", file=sys.stderr)
        return 0
    from pipelines.datagen.job import run_job

    report = run_job(
        spec,
        args.store,
        args.storage_options,
        address=args.address,
        workers=args.workers,
        in_process=args.in_process,
        progress=not args.no_progress,
        allow_version_change=args.allow_version_change,
        stale_lock_after=args.stale_lock_after,
    )
    status = report.status
    rate = 3600.0 * report.samples_written / max(report.seconds, 1e-9)
    print(
        f"{args.store}: {status['shards_done']}/{status['shards_total']} shards, {status['samples_done']} samples "
        f"({report.samples_written} in this run, {rate:.0f} samples/h)",
        file=sys.stderr,
    )
    if report.failures:
        for shard_index, error in sorted(report.failures.items()):
            print(f"shard {shard_index} failed: {error}", file=sys.stderr)
        print(f"{len(report.failures)} shard(s) failed; fix the cause and run again to resume", file=sys.stderr)
        return 1
    return 0 if report.complete else 1


def _status(args: argparse.Namespace) -> int:
    from orncbf.store import DatasetStore
    from orncbf.store.verify import verify_store

    status = DatasetStore(args.store, args.storage_options).status()
    if not args.verify:
        print(json.dumps(status, indent=2))
        return 0
    status["verify"] = verify_store(args.store, args.storage_options)
    print(json.dumps(status, indent=2))
    problems = status["verify"]["problems"]
    for problem in problems:
        print(f"orncbf datagen status: {problem}", file=sys.stderr)
    if problems:
        print(f"{args.store}: {len(problems)} problem(s) in done shards; regenerate those shards", file=sys.stderr)
        return 1
    return 0


def _check(spec: JobSpec) -> int:
    from pipelines.datagen.plan import JobPlan

    plan = JobPlan.from_spec(spec)
    summary = {
        "name": spec.name,
        "spec_hash": plan.spec_identity_hash,
        "samples": plan.layout.num_samples,
        "shards": plan.layout.num_shards,
        "solves_per_costmap": plan.solves_per_costmap,
        "value_patch_shape": list(plan.layout.patch_shape),
    }
    print(json.dumps(summary, indent=2))
    return 0
