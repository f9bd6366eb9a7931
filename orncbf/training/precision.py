"""The hypernetwork's training precision: what a spec's `precision` means on this device.

bf16 autocast of the CNN stages pays only where the hardware computes in bf16 (CPUs with
AVX512-BF16 or AMX, CUDA devices that support it); elsewhere oneDNN emulates it, slower
than float32. `auto` picks bf16 only where it was measured to pay and to keep the
validation metrics (a CPU with native BF16, docs/benchmarks.md), float32 elsewhere.
"""

from __future__ import annotations

import torch

from orncbf.model import Precision

REQUESTS = ("auto", "float32", "bf16")


class PrecisionError(ValueError):
    """A precision this device cannot compute in."""


def native_bf16(device: torch.device) -> bool:
    """Whether `device` computes bf16 matmuls and convolutions in hardware."""
    if device.type == "cpu":
        probes = [getattr(torch.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
        return any(probe() for probe in probes if probe is not None)
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return False


def resolve_precision(requested: str, device: torch.device) -> Precision:
    """float32 or bf16 for `requested` ('auto', 'float32' or 'bf16') on `device`."""
    if requested not in REQUESTS:
        raise PrecisionError(f"precision must be one of {list(REQUESTS)}, got {requested!r}")
    if requested == "float32":
        return "float32"
    native = native_bf16(device)
    if requested == "auto":
        return "bf16" if native and device.type == "cpu" else "float32"
    if not native:
        raise PrecisionError(
            f"precision = 'bf16' needs native bf16 on the training device ({device.type}: a CPU with "
            "AVX512-BF16 or AMX, or a CUDA device with bf16); this one has none, use 'auto' or 'float32'"
        )
    return "bf16"
