"""`orncbf train SPEC --store URI --out DIR [--workers N] [--address ADDR] [--resume]`.

One process without Ray by default; `--workers N` (N > 1, or the spec's num_workers) or
`--address` runs Ray Train with N workers (see `pipelines.training.ray_train`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from schemas.spec_file import read_spec_file
from schemas.train import TrainSpec, TrainSpecError, parse_train_spec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="train spec (.yaml, .yml or .json); see schemas/train.py")
    parser.add_argument("--store", required=True, help="dataset store: a local path or an fsspec URL (s3://...)")
    parser.add_argument("--out", required=True, type=Path, help="run directory: best/, last/, train_log.jsonl")
    parser.add_argument("--workers", type=int, help="Ray Train workers (overrides the spec's num_workers)")
    parser.add_argument("--address", help="join this Ray cluster (e.g. ray://head:10001 or auto)")
    parser.add_argument("--cpus-per-worker", type=float, default=1.0, help="CPUs each Ray worker reserves")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from last/")
    parser.add_argument(
        "--allow-dynamics-import",
        action="store_true",
        help="let the store's spec name dynamics by import path (this imports the code it names)",
    )


def load_spec(path: Path, workers: int | None) -> TrainSpec:
    data = read_spec_file(path, TrainSpecError)
    if workers is not None:
        if workers < 1:
            raise ValueError(f"--workers must be >= 1, got {workers}")
        data = {**data, "num_workers": workers}
    return parse_train_spec(data, source=str(path))


def run(args: argparse.Namespace) -> int:
    spec = load_spec(args.spec, args.workers)
    if spec.num_workers > 1 or args.address:
        from pipelines.training.ray_train import fit_on_ray

        records = fit_on_ray(
            spec,
            args.store,
            args.out,
            workers=spec.num_workers,
            address=args.address,
            resume=args.resume,
            cpus_per_worker=args.cpus_per_worker,
            allow_dynamics_import=args.allow_dynamics_import,
        )
    else:
        records = _fit_here(spec, args)
    _print_result(args.out, records)
    return 0


def _fit_here(spec: TrainSpec, args: argparse.Namespace) -> list[dict[str, Any]]:
    from orncbf.store import DatasetReader
    from orncbf.training import fit
    from orncbf.training.log import LOG_NAME, read_log
    from orncbf.training.loop import summary_line

    result = fit(
        spec,
        DatasetReader(args.store),
        args.out,
        resume=args.resume,
        progress=sys.stderr.isatty(),
        on_epoch=lambda record: print(summary_line(record, spec.epochs), file=sys.stderr, flush=True),
        allow_dynamics_import=args.allow_dynamics_import,
        on_notice=lambda line: print(f"orncbf train: {line}", file=sys.stderr, flush=True),
    )
    if result.calibration_error:
        print(f"orncbf train: warning: {result.calibration_error}", file=sys.stderr, flush=True)
    return read_log(args.out / LOG_NAME)


def _print_result(out: Path, records: list[dict[str, Any]]) -> None:
    """One JSON line on stdout: where the checkpoints are, the best epoch's metrics and best/'s margin."""
    from orncbf.checkpoints.format import CheckpointError
    from orncbf.checkpoints.read import read_manifest

    scored = [r for r in records if r.get("val_loss") is not None]
    best = min(scored, key=lambda r: r["val_loss"]) if scored else None
    try:
        calibrated = read_manifest(out / "best")[1].margin
        margin = None if calibrated is None else calibrated.to_dict()
    except CheckpointError:
        margin = None
    print(
        json.dumps(
            {
                "best": str(out / "best"),
                "last": str(out / "last"),
                "epochs": len(records),
                "best_epoch": best,
                "margin": margin,
            }
        )
    )
