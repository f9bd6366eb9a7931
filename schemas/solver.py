"""How an HJ solve runs and when it counts as converged, as a spec gives it.

One schema for the job spec's `solver`, the evaluation oracle's solve (`oracle` adds its
grid) and the flags of `orncbf solve`. The library's type is the frozen dataclass
`orncbf.solver_settings.SolverSettings` (importable without pydantic); each reader converts
once, with `SolverSettings.from_spec`. The defaults and the presets are the library's, taken
from it here: hj_reachability's `high` preset, converged when max |ΔV| on the patch stays
below 1 mm over 0.5 s of backward time, stopped unconverged after 20 s.
"""

from __future__ import annotations

from pydantic import Field

from orncbf.solver_settings import Accuracy, SolverSettings
from schemas.base import StrictModel

DEFAULTS = SolverSettings()


class SolverSpec(StrictModel):
    accuracy: Accuracy = Field(
        default=DEFAULTS.accuracy, description="hj_reachability's preset (upwind scheme, TVD-RK order)"
    )
    tolerance: float = Field(default=DEFAULTS.tolerance, gt=0, description="max |ΔV| (m) on the patch over one window")
    window: float = Field(default=DEFAULTS.window, gt=0, description="backward time (s) between convergence checks")
    max_time: float = Field(default=DEFAULTS.max_time, gt=0, description="backward horizon (s); unconverged past it")
