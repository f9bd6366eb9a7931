"""What resuming a run needs besides the weights, as two checkpoint files: the optimizer's
tensors (safetensors) and the epoch, learning rate and optimizer hyperparameters (JSON)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from orncbf.checkpoints.format import TRAINING_JSON, TRAINING_TENSORS, CheckpointError, json_bytes
from orncbf.checkpoints.weights import tensor_bytes, tensors_from_bytes


@dataclass(frozen=True)
class TrainingState:
    """The epoch just finished, its learning rate, the best validation loss so far and the optimizer."""

    epoch: int
    learning_rate: float
    best_val_loss: float | None
    optimizer: dict[str, Any]  # a torch optimizer state dict


def training_state_files(state: TrainingState) -> dict[str, bytes]:
    tensors, hyperparameters = _optimizer_to_files(state.optimizer)
    record = {
        "epoch": state.epoch,
        "learning_rate": state.learning_rate,
        "best_val_loss": state.best_val_loss,
        "optimizer": hyperparameters,
    }
    return {TRAINING_TENSORS: tensor_bytes(tensors), TRAINING_JSON: json_bytes(record)}


def training_state_from_files(files: Mapping[str, bytes], directory: Path) -> TrainingState:
    """The state in a verified checkpoint's `files`; refused if it was written without one."""
    if TRAINING_JSON not in files or TRAINING_TENSORS not in files:
        raise CheckpointError(f"{directory}: holds no training state ({TRAINING_JSON}); it cannot be resumed")
    record = json.loads(files[TRAINING_JSON])
    tensors = tensors_from_bytes(files[TRAINING_TENSORS], directory / TRAINING_TENSORS)
    optimizer = _optimizer_from_files(tensors, record["optimizer"])
    return TrainingState(int(record["epoch"]), float(record["learning_rate"]), record["best_val_loss"], optimizer)


def _optimizer_to_files(state_dict: Mapping[str, Any]) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Per-parameter tensors as 'state.<index>.<key>'; groups and non-tensor entries as JSON."""
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for index, entries in state_dict["state"].items():
        for key, value in entries.items():
            if isinstance(value, torch.Tensor):
                tensors[f"state.{index}.{key}"] = value
            else:
                scalars.setdefault(str(index), {})[key] = value
    groups = [
        {k: list(v) if isinstance(v, tuple) else v for k, v in group.items()} for group in state_dict["param_groups"]
    ]
    return tensors, {"param_groups": groups, "scalars": scalars}


def _optimizer_from_files(tensors: Mapping[str, torch.Tensor], hyperparameters: Mapping[str, Any]) -> dict[str, Any]:
    state: dict[int, dict[str, Any]] = {}
    for name, tensor in tensors.items():
        _, index, key = name.split(".", 2)
        state.setdefault(int(index), {})[key] = tensor
    for index, entries in hyperparameters.get("scalars", {}).items():
        state.setdefault(int(index), {}).update(entries)
    groups = [
        {k: tuple(v) if k == "betas" else v for k, v in group.items()} for group in hyperparameters["param_groups"]
    ]
    return {"state": state, "param_groups": groups}
