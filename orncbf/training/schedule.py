"""The optimizer and its learning-rate schedule (paper sec. V: Adam, 1e-4, ×0.1 at epochs 85 and 95).

The learning rate is a pure function of the epoch, so a resumed run sets it from the
epoch it continues at and needs no scheduler state.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch


def learning_rate(base: float, milestones: Sequence[int], gamma: float, epoch: int) -> float:
    """lr of epoch `epoch` (from 0): base·gamma^#{m ≤ epoch}, as MultiStepLR stepped per epoch."""
    return base * gamma ** sum(1 for m in milestones if m <= epoch)


def make_adam(
    parameters: Iterable[torch.nn.Parameter], lr: float, weight_decay: float = 0.0, *, fused: bool = False
) -> torch.optim.Adam:
    """Adam; `fused` runs one kernel over all parameters (on a CPU ~5× faster than torch's default per-tensor
    loop at paper size, docs/benchmarks.md; the same update up to rounding)."""
    return torch.optim.Adam(parameters, lr=lr, weight_decay=weight_decay, fused=fused)


def set_learning_rate(optimizer: torch.optim.Optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group["lr"] = lr
