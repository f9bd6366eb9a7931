"""Score checkpoints on one held-out store, side by side (the fit table of docs/training.md).

    python scripts/score_checkpoints.py --store runs/test_store --checkpoint A/best --checkpoint B/best \
        --out docs/evaluation/fit/scores.json

For each checkpoint, at every patch node of every sample in the store: RMSE, RMSE near the zero
level (|V| < 0.1 m), IoU of the safe sets, the false-safe rate at δ = 0, and the margin δ that
certifies a false-safe rate ≤ ε (one-sided 95 % Clopper-Pearson, as `orncbf calibrate`) with the
false-unsafe rate it costs. The store must share the checkpoints' grid; it should hold costmaps none
of them trained on (e.g. another datagen seed).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.read import read_manifest
from orncbf.fit_metrics import NEAR_ZERO
from orncbf.store import DatasetReader
from orncbf.training.batches import BatchSource, prefetch
from orncbf.training.calibration import fit_margin
from orncbf.training.geometry import DatasetGeometry


@torch.no_grad()
def node_values(checkpoint: str, reader: DatasetReader, geometry: DatasetGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(h, V) at every patch node of every sample, flattened."""
    model = load_checkpoint(checkpoint).model.eval()
    origin = torch.tensor(geometry.origin)
    hs, values = [], []
    for batch in prefetch(BatchSource(reader, geometry).validation(np.arange(len(reader)), 32)):
        hs.append(model(batch.sdf, batch.states, origin, geometry.resolution).double().numpy().ravel())
        values.append(batch.value.double().numpy().ravel())
    return np.concatenate(hs), np.concatenate(values)


def score(h: np.ndarray, value: np.ndarray, epsilon: float) -> dict[str, float | int]:
    unsafe, safe = value <= 0, value > 0
    near = np.abs(value) < NEAR_ZERO
    fit = fit_margin(h[unsafe], epsilon, 0.95)
    union = np.count_nonzero((h > 0) | safe)
    return {
        "rmse": float(np.sqrt(np.mean((h - value) ** 2))),
        "near_zero_rmse": float(np.sqrt(np.mean((h[near] - value[near]) ** 2))),
        "iou": float(np.count_nonzero((h > 0) & safe) / union),
        "false_safe": float(np.mean(h[unsafe] > 0)),
        "false_unsafe": float(np.mean(h[safe] <= 0)),
        "delta": fit.delta,
        "false_unsafe_at_delta": float(np.mean(h[safe] - fit.delta <= 0)),
        "nodes_unsafe": int(unsafe.sum()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--store", required=True)
    parser.add_argument("--checkpoint", action="append", required=True)
    parser.add_argument("--epsilon", type=float, default=0.01)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    reader = DatasetReader(args.store)
    geometry = DatasetGeometry.from_reader(reader)
    rows = []
    for checkpoint in args.checkpoint:
        manifest = read_manifest(checkpoint)[1]
        row = {
            "checkpoint": checkpoint,
            "epoch": manifest.epoch,
            **score(*node_values(checkpoint, reader, geometry), args.epsilon),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)  # noqa: T201
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        body = {"store": args.store, "samples": len(reader), "epsilon": args.epsilon, "rows": rows}
        args.out.write_text(json.dumps(body, indent=1) + "\n")


if __name__ == "__main__":
    main()
