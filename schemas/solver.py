"""How an HJ solve runs and when it counts as converged, as a spec gives it.

One schema for the job spec's `solver`, the evaluation oracle's solve (`oracle` adds its
grid) and the flags of `orncbf solve`. The library's type is the frozen dataclass
`orncbf.solver_settings.SolverSettings` (importable without pydantic); each reader converts
once, with `SolverSettings.from_spec`. The defaults and the presets are the library's, taken
from it here: hj_reachability's `high` preset, converged when max |ΔV| on the patch stays
below 1 mm over 0.5 s of backward time, stopped unconverged after 20 s, hj's extrapolation
beyond the positional edges.

`position_boundary` is left out of the dumped spec while it is the default: a spec is stored
and hashed as dumped (`orncbf.store.attributes.spec_hash`), and every store made before the
field existed was hashed without it, so a spec that does not set it, or sets the default,
keeps that hash and resumes those stores.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, SerializerFunctionWrapHandler, ValidationInfo, field_validator, model_serializer

from orncbf.solver_settings import POSITION_BOUNDARIES, Accuracy, PositionBoundary, SolverSettings
from schemas.base import StrictModel

DEFAULTS = SolverSettings()


class SolverSpec(StrictModel):
    accuracy: Accuracy = Field(
        default=DEFAULTS.accuracy, description="hj_reachability's preset (upwind scheme, TVD-RK order)"
    )
    tolerance: float = Field(default=DEFAULTS.tolerance, gt=0, description="max |ΔV| (m) on the patch over one window")
    window: float = Field(default=DEFAULTS.window, gt=0, description="backward time (s) between convergence checks")
    max_time: float = Field(default=DEFAULTS.max_time, gt=0, description="backward horizon (s); unconverged past it")
    position_boundary: PositionBoundary = Field(
        default=DEFAULTS.position_boundary,
        description="V beyond the positional edges: hj's extrapolation, the edge value, or the edge value "
        "moved as F is extrapolated (the last two need accuracy high)",
    )

    @field_validator("position_boundary")
    @classmethod
    def _boundary_has_its_scheme(cls, boundary: PositionBoundary, info: ValidationInfo) -> PositionBoundary:
        # The other edges exist in orncbf's sliced WENO3 only, the `high` preset's scheme (a spec's
        # solves always take orncbf's upwind derivatives). A field check, so that the message names
        # this field (and `--position-boundary` as a flag); `accuracy`, declared first, is in `info`.
        accuracy = info.data.get("accuracy")
        if boundary != DEFAULTS.position_boundary and accuracy is not None and accuracy != "high":
            others = " and ".join(repr(b) for b in POSITION_BOUNDARIES if b != DEFAULTS.position_boundary)
            raise ValueError(
                f"with accuracy {accuracy!r} only {DEFAULTS.position_boundary!r} is accepted; "
                f"{others} need accuracy 'high' (orncbf's WENO3)"
            )
        return boundary

    @model_serializer(mode="wrap")
    def _without_default_boundary(self, dump: SerializerFunctionWrapHandler) -> Any:
        data = dump(self)
        if isinstance(data, dict) and data.get("position_boundary") == DEFAULTS.position_boundary:
            del data["position_boundary"]  # the hash of every spec made before the field (module docstring)
        return data
