"""What a training epoch spends on store reads, and what holding the samples in memory saves.

    python bench/train_reads.py --store URI [--spec SPEC] [--epochs 2] [--rounds 2] [--json OUT]

1. reads: one epoch's training batches (batch 16, the spec's seed) read per batch from the
   store, as every run did before `memory_gib`, against the same batches from memory (the
   one store-ordered fill counted apart); CPU and wall seconds, and a check that every batch
   is the same bit for bit.
2. epochs: `orncbf.training.run.fit` of SPEC for --epochs, per-batch reads (`memory_gib: 0`)
   against held samples (the default), eager and with `compile: true`, the four variants in
   turns for --rounds rounds so that all see the same load; s per epoch (the last epoch: the
   first of a compiled run holds its compile), and whether the logged losses agree.

The default SPEC is the quickstart's (orncbf_cli/quickstart_specs/train.yaml). Run it on the
store it trains on (e.g. the quickstart's runs/quickstart/store); torch keeps its default
threads, as `orncbf train` does.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))

from orncbf.store import DatasetReader  # noqa: E402
from orncbf.training.batches import BatchSource, split_positions  # noqa: E402
from orncbf.training.geometry import DatasetGeometry  # noqa: E402
from orncbf.training.held_samples import GIB  # noqa: E402
from orncbf.training.run import fit  # noqa: E402
from schemas.train import parse_train_spec  # noqa: E402

QUICKSTART_SPEC = REPO / "orncbf_cli" / "quickstart_specs" / "train.yaml"


def timed(work: Any) -> tuple[float, float, Any]:
    cpu, wall = time.process_time(), time.perf_counter()
    result = work()
    return time.process_time() - cpu, time.perf_counter() - wall, result


def reads(reader: DatasetReader, seed: int, val_fraction: float) -> dict[str, Any]:
    geometry = DatasetGeometry.from_reader(reader)
    train, validation = split_positions(reader, val_fraction, seed)
    per_batch, held = BatchSource(reader, geometry), BatchSource(reader, geometry)
    steps = per_batch.training_epoch(train, 16, seed, 0)
    fill_cpu, fill_wall, _ = timed(lambda: held.hold(np.concatenate([train, validation]), 64 * GIB))
    store_cpu, store_wall, from_store = timed(lambda: [per_batch.load_training(s) for s in steps])
    memory_cpu, memory_wall, from_memory = timed(lambda: [held.load_training(s) for s in steps])
    same = all(
        torch.equal(a.sdf, b.sdf) and torch.equal(a.value, b.value) and torch.equal(a.states, b.states)
        for a, b in zip(from_store, from_memory, strict=True)
    )
    return {
        "batches": len(steps),
        "per_batch_cpu_s": store_cpu,
        "per_batch_wall_s": store_wall,
        "held_cpu_s": memory_cpu,
        "held_wall_s": memory_wall,
        "fill_cpu_s": fill_cpu,
        "fill_wall_s": fill_wall,
        "held_mib": held.held.nbytes / 2**20 if held.held is not None else 0.0,
        "same_batches": same,
    }


def epochs(reader: DatasetReader, spec_dict: dict[str, Any], epochs: int, rounds: int) -> dict[str, Any]:
    variants = {  # every knob set: the spec's own `compile` (the quickstart's is auto) must not leak in
        "per-batch reads": {"memory_gib": 0, "compile": False},
        "held": {"memory_gib": 64, "compile": False},
        "per-batch reads, compile": {"memory_gib": 0, "compile": True},
        "held, compile": {"memory_gib": 64, "compile": True},
    }
    found: dict[str, list[dict[str, float]]] = {name: [] for name in variants}
    losses: dict[str, list[tuple[float, float]]] = {}
    for _ in range(rounds):
        for name, change in variants.items():
            settings = {"epochs": epochs, "calibration": None, "tensorboard": False, **change}
            spec = parse_train_spec({**spec_dict, **settings})
            with tempfile.TemporaryDirectory() as out:
                records = fit(spec, reader, Path(out) / "run", progress=False).records
            found[name].append({"last_epoch_s": records[-1]["seconds"], "first_epoch_s": records[0]["seconds"]})
            losses[name] = [(r["train_loss"], r["val_loss"]) for r in records]
    base = np.median([r["last_epoch_s"] for r in found["per-batch reads"]])
    summary = {
        name: {
            "last_epoch_s": [r["last_epoch_s"] for r in runs],
            "first_epoch_s": [r["first_epoch_s"] for r in runs],
            "speed_up": float(base / np.median([r["last_epoch_s"] for r in runs])),
        }
        for name, runs in found.items()
    }
    eager_same = losses["per-batch reads"] == losses["held"]
    compiled_same = losses["per-batch reads, compile"] == losses["held, compile"]
    return {"variants": summary, "eager_losses_equal": eager_same, "compiled_losses_equal": compiled_same}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", required=True, help="a dataset store the spec can train on")
    parser.add_argument("--spec", type=Path, default=QUICKSTART_SPEC)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    import yaml

    spec_dict = yaml.safe_load(args.spec.read_text())
    spec = parse_train_spec(spec_dict)
    reader = DatasetReader(args.store)
    load = os.getloadavg()
    print(f"store {args.store}: {len(reader)} samples; load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    read = reads(reader, spec.seed, spec.val_fraction)
    print(
        f"reads, {read['batches']} batches: per batch {read['per_batch_cpu_s']:.2f} CPU s "
        f"({read['per_batch_wall_s']:.2f} wall), held {read['held_cpu_s']:.3f} CPU s "
        f"(fill once {read['fill_cpu_s']:.2f} CPU s, {read['held_mib']:.0f} MiB); "
        f"{read['per_batch_cpu_s'] / max(read['held_cpu_s'] + read['fill_cpu_s'], 1e-9):.1f}x with the fill; "
        f"same batches: {read['same_batches']}"
    )
    epoch = epochs(reader, spec_dict, args.epochs, args.rounds)
    for name, found in epoch["variants"].items():
        print(
            f"{name:26s} last epoch {', '.join(f'{s:.1f}' for s in found['last_epoch_s'])} s "
            f"(first {', '.join(f'{s:.1f}' for s in found['first_epoch_s'])} s), "
            f"{found['speed_up']:.2f}x per-batch reads"
        )
    print(f"losses equal, eager: {epoch['eager_losses_equal']}; compiled: {epoch['compiled_losses_equal']}")
    load = os.getloadavg()
    print(f"load at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if args.json:
        args.json.write_text(json.dumps({"store": args.store, "reads": read, "epochs": epoch}, indent=1) + "\n")


if __name__ == "__main__":
    main()
