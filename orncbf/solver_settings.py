"""How an HJ solve runs and when it counts as converged (no JAX import here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol

Accuracy = Literal["low", "medium", "high", "very_high"]
ACCURACIES: tuple[Accuracy, ...] = ("low", "medium", "high", "very_high")
Upwind = Literal["orncbf", "hj_reachability"]
UPWINDS: tuple[Upwind, ...] = ("orncbf", "hj_reachability")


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
    """

    accuracy: Accuracy = "high"
    tolerance: float = 1e-3
    window: float = 0.5
    max_time: float = 20.0
    cfl: float = 0.75
    patch: tuple[int, int] = (16, 16)
    upwind: Upwind = "orncbf"

    def __post_init__(self) -> None:
        if self.accuracy not in ACCURACIES:
            raise ValueError(f"solver.accuracy must be one of {ACCURACIES}, got {self.accuracy!r}")
        if self.upwind not in UPWINDS:
            raise ValueError(f"solver.upwind must be one of {UPWINDS}, got {self.upwind!r}")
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
        )

    @classmethod
    def reference(cls, **overrides: Any) -> SolverSettings:
        """A tight setting for reference solutions: very high accuracy, 1e-5 tolerance."""
        return cls(**{"accuracy": "very_high", "tolerance": 1e-5, "window": 0.25, "max_time": 40.0, **overrides})

    def to_hj(self) -> Any:
        """hj_reachability's settings for this preset (imports JAX)."""
        import hj_reachability as hj

        return hj.SolverSettings.with_accuracy(self.accuracy, CFL_number=self.cfl)
