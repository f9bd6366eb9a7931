"""`orncbf plot CHECKPOINT --store URI --sample K --out FIG.png`.

FIG.png: for store sample K, the HJ target V on the training patch (colour, zero level
black) and the learned h's zero level (red dashed) over the costmap, on the slices of
paper Fig. 3 (θ = π/2 first for Dubins; velocity slices for the double integrator).
FIG_curves.png: the training curves from the `train_log.jsonl` beside the checkpoint.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", type=Path, help="a checkpoint directory (e.g. runs/x/best)")
    parser.add_argument("--store", required=True, help="the dataset store to take the sample from")
    parser.add_argument("--sample", type=int, default=0, help="reader position of the sample (default 0)")
    parser.add_argument("--out", required=True, type=Path, help="output PNG")
    parser.add_argument(
        "--allow-dynamics-import",
        action="store_true",
        help="let the store's spec name dynamics by import path (this imports the code it names)",
    )


def run(args: argparse.Namespace) -> int:
    import torch

    from orncbf.checkpoints.load import load_checkpoint
    from orncbf.grid import StateGrid, central_patch_slices
    from orncbf.plotting import plot_training_curves, plot_value_slices
    from orncbf.store import DatasetReader
    from orncbf.training.geometry import DatasetGeometry
    from orncbf.training.log import LOG_NAME, read_log

    if args.out.suffix.lower() != ".png":
        raise ValueError(f"--out must end in .png, got {str(args.out)!r}")
    checkpoint = load_checkpoint(args.checkpoint)
    reader = DatasetReader(args.store)
    if not 0 <= args.sample < len(reader):
        raise ValueError(f"--sample {args.sample} is outside the store's samples 0..{len(reader) - 1}")
    geometry = DatasetGeometry.from_reader(reader, args.allow_dynamics_import)
    if geometry.patch_coordinates != checkpoint.manifest.geometry.grid.patch_coordinates:
        raise ValueError(f"the store {args.store!r} has another patch grid than the checkpoint was trained on")
    sample = reader.read([args.sample], fields=("occupancy", "sdf", "value"))
    states = torch.from_numpy(geometry.patch_states())[None]  # (1, P, n)
    with torch.no_grad():
        h = checkpoint.model(
            torch.from_numpy(sample["sdf"]), states, torch.tensor(geometry.origin), geometry.resolution
        )
    learned = h[0].numpy().reshape(geometry.patch_shape)
    patch_grid = StateGrid(
        tuple(np.asarray(c) for c in geometry.patch_coordinates),
        geometry.state_names,
        geometry.dynamics.periodic_dims,
        geometry.resolution,
    )
    window = central_patch_slices(geometry.costmap_shape, (geometry.patch_shape[0], geometry.patch_shape[1]))[:2]
    variant = checkpoint.manifest.variant
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot_value_slices(
        args.out,
        patch_grid,
        sample["value"][0],
        sample["occupancy"][0][window],
        title=f"sample {args.sample}: HJ target V (black: V = 0)",
        comparison=learned,
        comparison_label=f"learned {variant} h",
    )
    written = [str(args.out)]
    records = read_log(checkpoint.path.parent / LOG_NAME)
    if records:
        curves = args.out.with_name(args.out.stem + "_curves.png")
        run_name = (checkpoint.manifest.train_spec or {}).get("name")
        plot_training_curves(curves, records, title=f"{run_name} ({variant})")
        written.append(str(curves))
    print("wrote " + ", ".join(written))
    return 0
