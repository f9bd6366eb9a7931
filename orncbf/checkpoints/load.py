"""Loading a verified checkpoint: the model is rebuilt from the manifest alone, nothing is unpickled."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import torch

from orncbf.checkpoints.format import WEIGHTS, CheckpointError
from orncbf.checkpoints.manifest import CheckpointManifest
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.training_state import TrainingState, training_state_from_files
from orncbf.checkpoints.weights import non_finite_tensors, tensors_from_bytes
from orncbf.model import CBFModel


@dataclass(frozen=True)
class Checkpoint:
    """A loaded, verified checkpoint: the model (eval mode) and its manifest."""

    path: Path
    model: CBFModel
    manifest: CheckpointManifest


def load_checkpoint(path: str | os.PathLike[str], device: str | torch.device = "cpu") -> Checkpoint:
    """Verify and load a checkpoint."""
    return _load(path, device)[0]


def load_training_state(path: str | os.PathLike[str]) -> tuple[Checkpoint, TrainingState]:
    """The checkpoint (on the CPU) and its resume state; refused if it was written without one."""
    checkpoint, files = _load(path, "cpu")
    return checkpoint, training_state_from_files(files, checkpoint.path)


def _load(path: str | os.PathLike[str], device: str | torch.device) -> tuple[Checkpoint, dict[str, bytes]]:
    directory, manifest, files = read_manifest(path)
    weights = tensors_from_bytes(files[WEIGHTS], directory / WEIGHTS)
    model = CBFModel(manifest.model)
    expected = model.state_dict()
    if set(weights) != set(expected) or any(weights[k].shape != v.shape for k, v in expected.items()):
        missing, extra = sorted(set(expected) - set(weights)), sorted(set(weights) - set(expected))
        raise CheckpointError(
            f"{directory / WEIGHTS}: does not fit the manifest's model (missing {missing[:5]}, unexpected "
            f"{extra[:5]}, or shapes differ)"
        )
    if bad := non_finite_tensors(weights):
        raise CheckpointError(
            f"{directory / WEIGHTS}: non-finite (NaN or infinite) weights in {bad[:5]}; the run that wrote it "
            "diverged, and serving it would answer NaN"
        )
    model.load_state_dict(weights)
    return Checkpoint(directory, model.to(device).eval(), manifest), files
