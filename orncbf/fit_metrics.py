"""How well a learned h fits the HJ value V (validation metrics of training; pure torch, no I/O).

Metrics are kept as additive sums (`ValueMetrics`) so that batches, epochs and DDP
workers combine exactly: add the per-batch sums (or all-reduce `as_tensor()`), then
read the ratios once. Rates are pooled over points, not averaged over batches.

"Safe" means h > 0 for the model and V > 0 for the target; the zero level itself is
unsafe for both (the CBF safe set is {h ≥ 0}, but a point at exactly 0 is on the
boundary and the classification counts it with the failures, the conservative side).

- rmse: √mean((h − V)²) over all points; near_zero_rmse: the same over |V| < near_zero
  (0.1 m by default), where the safe/unsafe decision is made.
- iou: |{h > 0} ∩ {V > 0}| / |{h > 0} ∪ {V > 0}|.
- false_safe_rate: #(h > 0 and V ≤ 0) / #(V ≤ 0), the fraction of truly unsafe points
  called safe — the safety-critical error. Denominator: the points with V ≤ 0.
- false_unsafe_rate: #(h ≤ 0 and V > 0) / #(V > 0), the conservatism. Denominator: V > 0.
- occupied_nonnegative (orn): how many points sampled inside observed occupied cells
  have h ≥ 0; ORN-CBF makes it 0 by construction.
A ratio whose denominator is 0 is NaN (reported as None by `summary`).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields
from typing import Any

import torch

NEAR_ZERO = 0.1  # metres: |V| below this is the "near the zero level" band


@dataclass(frozen=True)
class ValueMetrics:
    """Sums over points; `a + b` pools two sets of points."""

    points: float = 0.0
    squared_error: float = 0.0
    near_zero_points: float = 0.0
    near_zero_squared_error: float = 0.0
    true_safe: float = 0.0  # h > 0, V > 0
    false_safe: float = 0.0  # h > 0, V ≤ 0
    false_unsafe: float = 0.0  # h ≤ 0, V > 0
    true_unsafe: float = 0.0  # h ≤ 0, V ≤ 0
    occupied_points: float = 0.0
    occupied_nonnegative: float = 0.0  # h ≥ 0 inside an occupied cell

    def __add__(self, other: ValueMetrics) -> ValueMetrics:
        return ValueMetrics(*(a + b for a, b in zip(astuple(self), astuple(other), strict=True)))

    def as_tensor(self) -> torch.Tensor:
        """The sums as a float64 vector (for `torch.distributed.all_reduce`)."""
        return torch.tensor(astuple(self), dtype=torch.float64)

    @classmethod
    def from_tensor(cls, sums: torch.Tensor) -> ValueMetrics:
        return cls(*(float(v) for v in sums.tolist()))

    @property
    def rmse(self) -> float:
        return math.sqrt(_ratio(self.squared_error, self.points))

    @property
    def near_zero_rmse(self) -> float:
        return math.sqrt(_ratio(self.near_zero_squared_error, self.near_zero_points))

    @property
    def iou(self) -> float:
        return _ratio(self.true_safe, self.true_safe + self.false_safe + self.false_unsafe)

    @property
    def false_safe_rate(self) -> float:
        return _ratio(self.false_safe, self.false_safe + self.true_unsafe)

    @property
    def false_unsafe_rate(self) -> float:
        return _ratio(self.false_unsafe, self.false_unsafe + self.true_safe)

    def summary(self) -> dict[str, Any]:
        """JSON-able ratios and counts (None where undefined)."""
        ratios = {
            name: getattr(self, name)
            for name in ("rmse", "near_zero_rmse", "iou", "false_safe_rate", "false_unsafe_rate")
        }
        counts = {f.name: int(getattr(self, f.name)) for f in fields(self) if "error" not in f.name}
        return {**{k: None if math.isnan(v) else v for k, v in ratios.items()}, **counts}


def _ratio(numerator: float, denominator: float) -> float:
    return numerator / denominator if denominator > 0 else math.nan


def value_metrics(h: torch.Tensor, value: torch.Tensor, near_zero: float = NEAR_ZERO) -> ValueMetrics:
    """Sums for h against V at the same points (any equal shapes)."""
    if h.shape != value.shape:
        raise ValueError(f"h and value must have the same shape, got {tuple(h.shape)} and {tuple(value.shape)}")
    h, value = h.detach().double(), value.detach().double()
    squared = (h - value).square()
    near = value.abs() < near_zero
    predicted_safe, safe = h > 0, value > 0
    return ValueMetrics(
        points=float(h.numel()),
        squared_error=float(squared.sum()),
        near_zero_points=float(near.sum()),
        near_zero_squared_error=float(squared[near].sum()),
        true_safe=float((predicted_safe & safe).sum()),
        false_safe=float((predicted_safe & ~safe).sum()),
        false_unsafe=float((~predicted_safe & safe).sum()),
        true_unsafe=float((~predicted_safe & ~safe).sum()),
    )


def obstacle_metrics(h_occupied: torch.Tensor, valid: torch.Tensor) -> ValueMetrics:
    """Sums for h at points inside occupied cells (`occupied_cell_points`); `valid` masks padding."""
    valid = valid.bool()
    return ValueMetrics(
        occupied_points=float(valid.sum()),
        occupied_nonnegative=float(((h_occupied.detach() >= 0) & valid).sum()),
    )


def occupied_cell_points(
    occupied: torch.Tensor,
    origin: torch.Tensor,
    resolution: float,
    per_observation: int,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Uniform random points inside the occupied cells of each observation.

    occupied (B, H, W) bool indexed [ix, iy] (under `orncbf.sdf`'s convention, d̄ < 0);
    origin (B, 2) or (2,) the lower-left corner. Cells are drawn uniformly among the
    occupied ones, then a point uniformly inside the cell's square. Returns points
    (B, M, 2) and valid (B, M); an observation without occupied cells gets M invalid
    points (at its origin).
    """
    b, h, w = occupied.shape
    cells = occupied.reshape(b, h * w).double()  # (B, H·W)
    valid = (cells.sum(dim=1) > 0)[:, None].expand(b, per_observation)  # (B, M)
    draw = torch.where(valid[:, :1], cells, torch.ones_like(cells))  # multinomial needs some mass
    index = torch.multinomial(draw, per_observation, replacement=True, generator=generator)  # (B, M)
    cell = torch.stack([index // w, index % w], dim=-1).double()  # (B, M, 2)
    inside = torch.rand((b, per_observation, 2), generator=generator, dtype=torch.float64)
    origin = torch.as_tensor(origin, dtype=torch.float64).reshape(-1, 1, 2)
    points = origin + torch.where(valid[..., None], cell + inside, torch.zeros_like(cell)) * resolution
    return points, valid.clone()
