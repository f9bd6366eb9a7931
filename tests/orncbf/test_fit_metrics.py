"""Validation metrics against hand-computed examples; pooling is exact."""

import json
import math

import numpy as np
import pytest
import torch

from orncbf.fit_metrics import ValueMetrics, obstacle_metrics, occupied_cell_points, value_metrics

# V:  unsafe unsafe unsafe  safe  safe  safe  (V ≤ 0 is unsafe)
VALUE = torch.tensor([-1.0, -0.05, 0.0, 0.05, 1.0, 2.0])
H = torch.tensor([-0.5, 0.1, 0.0, -0.05, 1.0, 2.5])


def test_metrics_by_hand():
    m = value_metrics(H, VALUE)
    # errors (0.5, 0.15, 0, 0.1, 0, 0.5)
    assert m.rmse == pytest.approx(math.sqrt((0.25 + 0.0225 + 0.01 + 0.25) / 6))
    # |V| < 0.1: indices 1, 2, 3 → errors 0.15, 0, 0.1
    assert m.near_zero_rmse == pytest.approx(math.sqrt((0.0225 + 0.01) / 3))
    # predicted safe (h > 0): 1, 4, 5; safe (V > 0): 3, 4, 5
    assert (m.true_safe, m.false_safe, m.false_unsafe, m.true_unsafe) == (2, 1, 1, 2)
    assert m.iou == pytest.approx(2 / 4)
    assert m.false_safe_rate == pytest.approx(1 / 3)  # of the 3 points with V ≤ 0
    assert m.false_unsafe_rate == pytest.approx(1 / 3)  # of the 3 points with V > 0


def test_pooling_equals_computing_on_the_union():
    generator = torch.Generator().manual_seed(0)
    h, value = torch.randn(2, 300, generator=generator), torch.randn(2, 300, generator=generator)
    pooled = value_metrics(h[0], value[0]) + value_metrics(h[1], value[1])
    whole = value_metrics(h, value)
    for name in ("rmse", "near_zero_rmse", "iou", "false_safe_rate", "false_unsafe_rate"):
        assert getattr(pooled, name) == pytest.approx(getattr(whole, name))
    assert ValueMetrics.from_tensor(pooled.as_tensor()) == pooled


def test_undefined_ratios_are_nan_and_none_in_the_summary():
    m = value_metrics(torch.tensor([1.0, 2.0]), torch.tensor([0.5, 3.0]))  # no unsafe, no near-zero point
    assert math.isnan(m.false_safe_rate) and math.isnan(m.near_zero_rmse)
    summary = json.loads(json.dumps(m.summary(), allow_nan=False))
    assert summary["false_safe_rate"] is None and summary["iou"] == 1.0 and summary["points"] == 2


def test_occupied_cell_points_lie_in_occupied_cells():
    occupied = torch.zeros(3, 5, 4, dtype=torch.bool)
    occupied[0, 1, 2] = occupied[0, 4, 0] = True
    occupied[1] = True
    # observation 2 has no obstacle
    origin, resolution = torch.tensor([-0.25, -0.2]), 0.1
    points, valid = occupied_cell_points(occupied, origin, resolution, 500, torch.Generator().manual_seed(1))
    assert points.shape == (3, 500, 2) and valid[:2].all() and not valid[2].any()
    cell = np.floor((points - origin).numpy() / resolution).astype(int)
    for b in range(2):
        assert occupied[b].numpy()[cell[b, :, 0], cell[b, :, 1]].all()
    assert len({tuple(c) for c in cell[0]}) == 2  # both cells drawn
    h = torch.ones(3, 500)
    assert obstacle_metrics(h, valid).occupied_nonnegative == 1000
    assert obstacle_metrics(-h, valid).occupied_nonnegative == 0


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match="same shape"):
        value_metrics(torch.zeros(3), torch.zeros(4))
