"""The hypernetwork's training precision: whether this device can take a spec's `precision`.

bf16 autocast of the CNN stages pays only where the hardware computes in bf16 (CPUs with
AVX512-BF16 or AMX, CUDA devices that support it); elsewhere bf16 is emulated (not measured
here, not expected to pay), so a bf16 run there is refused rather than slowed. float32 stays the
default: at equal epochs bf16 costs a little validation loss and, with a quarter of the
points, some false-safe rate (docs/benchmarks.md, "Training, paper size: the step itself").
"""

from __future__ import annotations

import torch

from orncbf.model import PRECISIONS, Precision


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


def check_precision(precision: str, device: torch.device) -> Precision:
    """`precision` ('float32' or 'bf16') if `device` can train in it; PrecisionError otherwise."""
    if precision not in PRECISIONS:
        raise PrecisionError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    if precision == "bf16" and not native_bf16(device):
        raise PrecisionError(
            f"precision = 'bf16' needs native bf16 on the training device ({device.type}: a CPU with "
            "AVX512-BF16 or AMX, or a CUDA device with bf16); this one has none, use 'float32'"
        )
    return "bf16" if precision == "bf16" else "float32"
