"""How an HJ solve runs and when it counts as converged (no JAX import here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol

Accuracy = Literal["low", "medium", "high", "very_high"]
ACCURACIES: tuple[Accuracy, ...] = ("low", "medium", "high", "very_high")
Upwind = Literal["orncbf", "hj_reachability"]
UPWINDS: tuple[Upwind, ...] = ("orncbf", "hj_reachability")
PositionBoundary = Literal["away_from_zero", "constant", "along_failure"]
POSITION_BOUNDARIES: tuple[PositionBoundary, ...] = ("away_from_zero", "constant", "along_failure")


class SolverOptions(Protocol):
    """What a spec gives of a solve (`schemas.solver.SolverSpec`), read by attribute: the
    library imports no schema."""

    @property
    def accuracy(self) -> Accuracy: ...
    @property
    def tolerance(self) -> float: ...
    @property
    def window(self) -> float: ...
    @property
    def max_time(self) -> float: ...
    @property
    def position_boundary(self) -> PositionBoundary: ...


@dataclass(frozen=True)
class SolverSettings:
    """How a value function is computed and when it counts as converged.

    accuracy: hj_reachability's preset (upwind scheme and TVD-RK order).
    tolerance: max |ΔV| (m) over one `window` on the stored patch that counts as converged.
    window: backward time (s) between convergence checks.
    max_time: backward horizon (s) after which a solve stops unconverged.
    upwind: whose upwind derivatives a step uses: "orncbf" (the `high` preset's WENO3 sliced
      per axis, `orncbf.upwind`; other presets fall back to hj's) or "hj_reachability"
      (hj's own, through its grid). Equal to float32 rounding; "orncbf" is several times faster.
    position_boundary: the values beyond the positional edges of the grid (the ghost nodes of
      the upwind stencils): "away_from_zero", hj_reachability's extrapolation of V (the paper's);
      "constant", the edge's own value; "along_failure", the edge's value moved by the steps of
      hj's extrapolation of F (V − F constant outwards). Moving out of the grid, a negative edge
      value under hj's extrapolation keeps falling: on the double integrator's paper grid the
      edges swing by metres per window and the patch never settles; the other two converge, to
      fixed points that differ from hj's where the patch's fastest states reach an edge
      (docs/benchmarks.md). Only orncbf's WENO3 (`upwind="orncbf"`, `accuracy="high"`) has them.
    """

    accuracy: Accuracy = "high"
    tolerance: float = 1e-3
    window: float = 0.5
    max_time: float = 20.0
    cfl: float = 0.75
    patch: tuple[int, int] = (16, 16)
    upwind: Upwind = "orncbf"
    position_boundary: PositionBoundary = "away_from_zero"

    def __post_init__(self) -> None:
        if self.accuracy not in ACCURACIES:
            raise ValueError(f"solver.accuracy must be one of {ACCURACIES}, got {self.accuracy!r}")
        if self.upwind not in UPWINDS:
            raise ValueError(f"solver.upwind must be one of {UPWINDS}, got {self.upwind!r}")
        if self.position_boundary not in POSITION_BOUNDARIES:
            raise ValueError(
                f"solver.position_boundary must be one of {POSITION_BOUNDARIES}, got {self.position_boundary!r}"
            )
        if self.position_boundary != "away_from_zero" and (self.upwind, self.accuracy) != ("orncbf", "high"):
            raise ValueError(
                f"solver.position_boundary={self.position_boundary!r} needs upwind='orncbf' and accuracy='high' "
                f"(orncbf's WENO3), got upwind={self.upwind!r}, accuracy={self.accuracy!r}"
            )
        for name in ("tolerance", "window", "max_time", "cfl"):
            if not getattr(self, name) > 0:
                raise ValueError(f"solver.{name} must be > 0, got {getattr(self, name)!r}")

    @classmethod
    def from_spec(cls, options: SolverOptions, patch: tuple[int, int]) -> SolverSettings:
        """The settings a spec's solver options give, checking convergence on `patch`."""
        return cls(
            accuracy=options.accuracy,
            tolerance=options.tolerance,
            window=options.window,
            max_time=options.max_time,
            patch=patch,
            position_boundary=options.position_boundary,
        )

    @classmethod
    def reference(cls, **overrides: Any) -> SolverSettings:
        """A tight setting for reference solutions: very high accuracy, 1e-5 tolerance."""
        return cls(**{"accuracy": "very_high", "tolerance": 1e-5, "window": 0.25, "max_time": 40.0, **overrides})

    def to_hj(self) -> Any:
        """hj_reachability's settings for this preset (imports JAX)."""
        import hj_reachability as hj

        return hj.SolverSettings.with_accuracy(self.accuracy, CFL_number=self.cfl)
