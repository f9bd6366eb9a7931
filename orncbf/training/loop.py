"""One epoch of training and one pass of validation (pure torch).

Gradient equivalence across workers. Each worker's loss is its points' share of the
global batch mean times the worker count, `loss_scale`; DDP averages gradients over the
W workers, so the step is the gradient of the mean over the whole global batch, exactly
what one process takes (up to float summation order).

A step whose loss is not finite on any worker is skipped by every worker (the workers
agree through one all-reduce, so DDP's gradient exchange stays in step); after
`MAX_NON_FINITE_STEPS` such steps in a row the run stops with `NonFiniteLossError`
rather than train on, and write, a diverged model.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from orncbf.fit_metrics import ValueMetrics, obstacle_metrics, occupied_cell_points, value_metrics
from orncbf.losses import Loss
from orncbf.model import CBFModel
from orncbf.training.batches import Batch, BatchSource, Step, obstacle_generator, prefetch
from orncbf.training.collective import Collective
from orncbf.training.geometry import DatasetGeometry

MAX_NON_FINITE_STEPS = 3


class NonFiniteLossError(ValueError):
    """Training diverged: several consecutive steps had a NaN or infinite loss."""


@dataclass(frozen=True)
class Validation:
    loss: float
    metrics: ValueMetrics


def loss_scale(batch: Batch, world_size: int) -> float:
    """The factor that turns this worker's mean loss into its share of the global mean, × W."""
    return batch.value.numel() / batch.global_points * world_size


@dataclass(frozen=True)
class StepConfig:
    """What every training and validation step of a run shares."""

    loss: Loss
    geometry: DatasetGeometry  # the store's patch origin and resolution
    collective: Collective  # the workers the sums are pooled over
    device: torch.device


def train_epoch(
    model: nn.Module,
    source: BatchSource,
    steps: list[Step],
    *,
    optimizer: torch.optim.Optimizer,
    config: StepConfig,
    description: str = "",
    progress: bool = True,
) -> float:
    """One pass over `steps`; returns the training loss pooled over every point of the epoch."""
    from tqdm import tqdm

    loss, geometry, collective, device = config.loss, config.geometry, config.collective, config.device
    model.train()
    origin = torch.tensor(geometry.origin, device=device)
    sums = torch.zeros(2, dtype=torch.float64)  # Σ loss·points, Σ points
    bar = tqdm(total=len(steps), desc=description, unit="step", file=sys.stderr, disable=not progress, leave=False)
    skipped_in_a_row = 0
    for batch in prefetch(source.load_training(step) for step in steps):
        sdf, states, value = (t.to(device, non_blocking=True) for t in (batch.sdf, batch.states, batch.value))
        h = model(sdf, states, origin, geometry.resolution)
        batch_loss = loss(h, value)
        optimizer.zero_grad(set_to_none=True)
        non_finite = torch.tensor([0.0 if math.isfinite(float(batch_loss.detach())) else 1.0], dtype=torch.float64)
        if float(collective.all_sum(non_finite)[0]) > 0:
            skipped_in_a_row += 1
            if skipped_in_a_row >= MAX_NON_FINITE_STEPS:
                bar.close()
                raise NonFiniteLossError(
                    f"{description or 'training'}: non-finite training loss in {skipped_in_a_row} consecutive "
                    f"steps (the last {float(batch_loss.detach())}); the run diverged. Lower optimizer.lr, or check "
                    "the store for implausible values; no checkpoint of this epoch is written"
                )
            bar.update()
            continue
        skipped_in_a_row = 0
        (batch_loss * loss_scale(batch, collective.world_size)).backward()
        optimizer.step()
        sums += torch.tensor([float(batch_loss.detach()) * value.numel(), value.numel()], dtype=torch.float64)
        bar.update()
        bar.set_postfix(loss=f"{float(batch_loss.detach()):.4g}")
    bar.close()
    total = collective.all_sum(sums)
    return float(total[0] / total[1]) if total[1] > 0 else math.nan


@torch.no_grad()
def validate(
    model: CBFModel,
    source: BatchSource,
    positions: np.ndarray,
    *,
    config: StepConfig,
    batch_size: int,
    seed: int,
    obstacle_points: int,
) -> Validation:
    """Loss and `ValueMetrics` pooled over every patch point of the validation samples, and h at
    `obstacle_points` random points inside the occupied cells of each sample (orn makes h < 0
    there by construction; for on the count of h ≥ 0 shows what the construction buys)."""
    loss, geometry, collective, device = config.loss, config.geometry, config.collective, config.device
    model.eval()
    origin = torch.tensor(geometry.origin, device=device)
    lower, upper = (torch.as_tensor(b, dtype=torch.float64) for b in geometry.state_bounds())
    sums = torch.zeros(2, dtype=torch.float64)
    metrics = ValueMetrics()
    for batch in prefetch(source.validation(positions, batch_size)):
        sdf, states, value = (t.to(device) for t in (batch.sdf, batch.states, batch.value))
        params = model.emit(sdf)
        h = model.evaluate(params, sdf, states, origin, geometry.resolution)
        sums += torch.tensor([float(loss(h, value)) * value.numel(), value.numel()], dtype=torch.float64)
        metrics = metrics + value_metrics(h, value)
        if obstacle_points:
            occupied_states, valid = _occupied_states(batch, geometry, obstacle_points, lower, upper, seed)
            h_occupied = model.evaluate(params, sdf, occupied_states.to(device, sdf.dtype), origin, geometry.resolution)
            metrics = metrics + obstacle_metrics(h_occupied.cpu(), valid)
    total = collective.all_sum(torch.cat([sums, metrics.as_tensor()]))
    return Validation(float(total[0] / total[1]), ValueMetrics.from_tensor(total[2:]))


def _occupied_states(
    batch: Batch,
    geometry: DatasetGeometry,
    count: int,
    lower: torch.Tensor,
    upper: torch.Tensor,
    seed: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """States whose position is uniform inside an occupied cell (d̄ < 0 exactly there, `orncbf.sdf`),
    the other dims uniform over the patch span."""
    generator = obstacle_generator(seed, batch.positions)
    occupied = batch.sdf < 0
    points, valid = occupied_cell_points(occupied, torch.tensor(geometry.origin), geometry.resolution, count, generator)
    rest = torch.rand((*points.shape[:2], len(lower) - 2), generator=generator, dtype=torch.float64)
    others = lower[2:] + rest * (upper[2:] - lower[2:])
    return torch.cat([points, others], dim=-1), valid


def epoch_record(
    epoch: int, lr: float, train_loss: float, validation: Validation, seconds: float, samples: int
) -> dict[str, Any]:
    """The JSON-able per-epoch log line (NaN ratios become None)."""
    record: dict[str, Any] = {
        "epoch": epoch,
        "learning_rate": lr,
        "train_loss": _finite_or_none(train_loss),
        "val_loss": _finite_or_none(validation.loss),
        "seconds": seconds,
        "samples_per_second": samples / seconds if seconds > 0 else None,
    }
    record.update({f"val_{k}": v for k, v in validation.metrics.summary().items()})
    return record


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def summary_line(record: dict[str, Any], epochs: int) -> str:
    """One human-readable line per epoch record."""

    def show(name: str) -> str:
        value = record.get(name)
        return "-" if value is None else f"{value:.4g}"

    return (
        f"epoch {record['epoch'] + 1}/{epochs}  lr {record['learning_rate']:.3g}  train {show('train_loss')}  "
        f"val {show('val_loss')}  near-zero RMSE {show('val_near_zero_rmse')}  IoU {show('val_iou')}  "
        f"false-safe {show('val_false_safe_rate')}  inside-obstacle h>=0 {record['val_occupied_nonnegative']}  "
        f"{record['seconds']:.1f} s"
    )
