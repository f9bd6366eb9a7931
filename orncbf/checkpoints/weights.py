"""Tensors in and out of safetensors bytes, refusing what a checkpoint must never hold (NaN, ±inf)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_safetensors
from safetensors.torch import save as save_safetensors

from orncbf.checkpoints.format import FORMAT, CheckpointError


def non_finite_tensors(tensors: Mapping[str, torch.Tensor]) -> list[str]:
    """Names of the floating-point tensors that hold a NaN or an infinity."""
    return [
        name for name, tensor in tensors.items()
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all())
    ]  # fmt: skip


def tensor_bytes(tensors: Mapping[str, torch.Tensor]) -> bytes:
    """A safetensors file of `tensors` (contiguous, on the CPU), tagged with the checkpoint format."""
    return save_safetensors(
        {name: tensor.detach().cpu().contiguous() for name, tensor in tensors.items()}, metadata={"format": FORMAT}
    )


def tensors_from_bytes(data: bytes, where: Path) -> dict[str, torch.Tensor]:
    try:
        return load_safetensors(data)
    except (SafetensorError, ValueError) as error:
        raise CheckpointError(f"{where}: not a readable safetensors file ({error})") from None
