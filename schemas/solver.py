"""How an HJ solve runs and when it counts as converged, as a spec gives it.

One schema for the job spec's `solver`, the evaluation oracle's solve (`oracle` adds its
grid) and the flags of `orncbf solve`. The library's type is the frozen dataclass
`orncbf.solver_settings.SolverSettings` (importable without pydantic); each reader converts
once, with `SolverSettings.from_spec`. The defaults are the library's (tests/schemas holds
them equal): hj_reachability's `high` preset, converged when max |ΔV| on the patch stays
below 1 mm over 0.5 s of backward time, stopped unconverged after 20 s.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from schemas.base import StrictModel

Accuracy = Literal["low", "medium", "high", "very_high"]


class SolverSpec(StrictModel):
    accuracy: Accuracy = Field(default="high", description="hj_reachability's preset (upwind scheme, TVD-RK order)")
    tolerance: float = Field(default=1e-3, gt=0, description="max |ΔV| (m) on the patch over one window")
    window: float = Field(default=0.5, gt=0, description="backward time (s) between convergence checks")
    max_time: float = Field(default=20.0, gt=0, description="backward horizon (s); unconverged past it")
