"""Figures: slices of a value function with its zero level over the costmap."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np

from orncbf.grid import StateGrid


def default_slices(grid: StateGrid) -> list[dict[int, float]]:
    """Four informative slices of the non-positional dims (paper Fig. 3 uses θ = π/2)."""
    names = grid.state_names
    if names[2:] == ("theta",):
        return [{2: a} for a in (np.pi / 2, 0.0, -np.pi / 2, np.pi)]
    if names[2:] == ("vx", "vy"):
        return [{2: vx, 3: vy} for vx, vy in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-1.0, -1.0))]
    middle = {i: float(c[len(c) // 2]) for i, c in enumerate(grid.coordinates) if i >= 2}
    return [middle]


def nearest_slice_index(grid: StateGrid, fixed: dict[int, float]) -> tuple[Any, ...]:
    index: list[Any] = [slice(None), slice(None)]
    for axis in range(2, grid.ndim):
        coordinates = grid.coordinates[axis]
        target = fixed.get(axis, float(coordinates[len(coordinates) // 2]))
        distance = np.abs(coordinates - target)
        if axis in grid.periodic_dims:
            period = coordinates[1] - coordinates[0]
            span = period * len(coordinates)
            distance = np.minimum(distance % span, span - distance % span)
        index.append(int(np.argmin(distance)))
    return tuple(index)


def plot_value_slices(
    path: str | Path,
    grid: StateGrid,
    value: np.ndarray,
    occupancy: np.ndarray,
    title: str = "",
    comparison: np.ndarray | None = None,
    comparison_label: str = "learned h",
) -> None:
    """Write a PNG: per slice, V as colour, its zero level (black), obstacles (grey),
    and optionally a second function's zero level (red dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    slices = default_slices(grid)
    figure, axes = plt.subplots(1, len(slices), figsize=(4.2 * len(slices), 4.2), squeeze=False)
    half = grid.resolution * grid.shape[0] / 2, grid.resolution * grid.shape[1] / 2
    extent = (-half[0], half[0], -half[1], half[1])
    limit = float(np.nanmax(np.abs(value))) or 1.0
    for axis, fixed in zip(axes[0], slices, strict=True):
        index = nearest_slice_index(grid, fixed)
        chosen = ", ".join(f"{grid.state_names[a]}={grid.coordinates[a][index[a]]:.2f}" for a in range(2, grid.ndim))
        image = axis.imshow(value[index].T, origin="lower", extent=extent, cmap="RdBu", vmin=-limit, vmax=limit)
        axis.imshow(
            np.where(occupancy.T, 1.0, np.nan), origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1.5, alpha=0.8
        )
        x, y = grid.coordinates[0], grid.coordinates[1]
        axis.contour(x, y, value[index].T, levels=[0.0], colors="black", linewidths=1.5)
        if comparison is not None:
            axis.contour(x, y, comparison[index].T, levels=[0.0], colors="red", linestyles="--", linewidths=1.5)
        axis.set_title(chosen, fontsize=9)
        axis.set_xlabel("px (m)")
        axis.set_ylabel("py (m)")
        figure.colorbar(image, ax=axis, fraction=0.046)
    figure.suptitle(title + ("" if comparison is None else f"   (red dashed: {comparison_label} = 0)"))
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def plot_training_curves(path: str | Path, records: list[dict[str, Any]], title: str = "") -> None:
    """Write a PNG of per-epoch training records (`orncbf.training.log`): losses, RMSEs, IoU, error rates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("loss", ("train_loss", "val_loss"), True),
        ("RMSE (m)", ("val_rmse", "val_near_zero_rmse"), True),
        ("IoU of {h > 0} and {V > 0}", ("val_iou",), False),
        ("rates", ("val_false_safe_rate", "val_false_unsafe_rate"), False),
    ]
    epochs = [r["epoch"] for r in records]
    decays = [
        r["epoch"] for previous, r in itertools.pairwise(records) if r["learning_rate"] < previous["learning_rate"]
    ]
    figure, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6), squeeze=False)
    for axis, (label, names, log_scale) in zip(axes[0], panels, strict=True):
        for name in names:
            values = [np.nan if r.get(name) is None else r[name] for r in records]
            axis.plot(epochs, values, marker=".", label=name)
        for epoch in decays:
            axis.axvline(epoch, color="grey", linestyle=":", linewidth=1)
        if log_scale:
            axis.set_yscale("log")
        axis.set_xlabel("epoch")
        axis.set_title(label, fontsize=9)
        axis.legend(fontsize=8)
    figure.suptitle(title + ("   (dotted: learning-rate decay)" if decays else ""))
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
