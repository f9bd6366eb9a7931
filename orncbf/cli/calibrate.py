"""`orncbf calibrate CHECKPOINT --store STORE [--epsilon E] [--confidence C] [--min-delta M] [--split val|all]`.

(Re)chooses the checkpoint's safety margin δ (`orncbf.training.calibration`) and writes it
into its manifest in place, atomically; the weights are untouched, the checkpoint's id
(manifest sha256) changes. `val` (default) takes the checkpoint's validation costmaps of
the store it was trained on; `all` takes every sample of STORE (a store held out
entirely; on the training store itself the bound is optimistic).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", type=Path, help="a checkpoint directory (e.g. runs/x/best), rewritten in place")
    parser.add_argument("--store", required=True, help="dataset store: a local path or an fsspec URL")
    parser.add_argument("--epsilon", type=float, default=0.01, help="false-safe rate to certify, in (0, 1)")
    parser.add_argument("--confidence", type=float, default=0.95, help="of the Clopper-Pearson bound, in (0, 1)")
    parser.add_argument(
        "--min-delta",
        type=float,
        default=0.0,
        help="the least δ in metres, >= 0: δ = max(the certified δ, this) (the train spec's calibration.min_delta)",
    )
    parser.add_argument(
        "--split", choices=("val", "all"), default="val", help="the checkpoint's validation costmaps, or every sample"
    )
    parser.add_argument(
        "--allow-dynamics-import",
        action="store_true",
        help="let the store's spec name dynamics by import path (this imports the code it names)",
    )


def run(args: argparse.Namespace) -> int:
    for flag, level in (("--epsilon", args.epsilon), ("--confidence", args.confidence)):
        if not 0 < level < 1:  # NaN fails too
            raise ValueError(f"{flag} must be a number strictly between 0 and 1, got {level}")
    if not (math.isfinite(args.min_delta) and args.min_delta >= 0):
        raise ValueError(f"--min-delta must be a finite number >= 0 (metres), got {args.min_delta}")
    from orncbf.store import DatasetReader
    from orncbf.training.calibration import calibrate_checkpoint

    path, margin = calibrate_checkpoint(
        args.checkpoint,
        DatasetReader(args.store),
        args.split,
        args.epsilon,
        args.confidence,
        allow_dynamics_import=args.allow_dynamics_import,
        min_delta=args.min_delta,
    )
    certified = margin.certified_delta
    floor = (
        f" (certified {certified:.6g}, raised to min-delta)"
        if certified is not None and certified < margin.delta
        else ""
    )
    print(
        f"{path}: δ = {margin.delta:.6g} m{floor}; false-safe k/n = {margin.false_safe}/{margin.nodes} "
        f"unsafe patch nodes of {margin.costmaps} costmaps ({margin.samples.observations} samples, "
        f"split {margin.samples.split}); "
        f"Clopper-Pearson upper bound {margin.upper_bound:.4g} at confidence {margin.confidence} "
        f"<= epsilon {margin.epsilon}"
    )
    return 0
