"""The state grid of an HJ solve, as a job spec or checkpoint manifest carries it."""

from __future__ import annotations

from pydantic import Field, field_validator

from schemas.base import StrictModel

PAPER_GRID_SHAPES: dict[str, tuple[int, ...]] = {
    "dubins_car": (100, 100, 30),
    "double_integrator_2d": (80, 80, 20, 20),
}


class GridSpec(StrictModel):
    """Nodes per state dim. The positional dims (first two) must equal the costmap's
    cells per side, because positional nodes sit on cell centres; the others span the
    dynamics' bounds. `patch` is the central positional window that is stored."""

    shape: tuple[int, ...] = Field(description="nodes per state dim, e.g. (100, 100, 30)")
    patch: tuple[int, int] = Field(default=(16, 16), description="central positional patch (nodes)")

    @field_validator("shape")
    @classmethod
    def _shape_positive(cls, shape: tuple[int, ...]) -> tuple[int, ...]:
        if len(shape) < 2 or any(n < 3 for n in shape):
            raise ValueError(f"every dim needs at least 3 nodes and there must be at least 2 dims, got {shape}")
        return shape

    @field_validator("patch")
    @classmethod
    def _patch_positive(cls, patch: tuple[int, int]) -> tuple[int, int]:
        if any(n < 1 for n in patch):
            raise ValueError(f"patch sides must be >= 1, got {patch}")
        return patch

    @classmethod
    def paper(cls, dynamics: str) -> GridSpec:
        """The paper's grid for a built-in robot (100×100×30 Dubins, 80×80×20×20 double integrator)."""
        return cls(shape=PAPER_GRID_SHAPES[dynamics])
