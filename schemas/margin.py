"""The calibrated safety margin δ of a checkpoint: the manifest's `margin` object.

`orncbf train` (at the end) and `orncbf calibrate` write it (`orncbf.training.calibration`);
the model server shows it in `GET /v1/model` and puts `margin = delta` into every weights
payload, whose runtime then returns h − δ. A manifest without it means δ = 0.

The certificate: at the patch nodes of the held-out samples with V ≤ 0, h − δ > 0 at
`false_safe` of `nodes`; `upper_bound` is the one-sided Clopper-Pearson bound at
`confidence` on that false-safe rate, and it is ≤ `epsilon`. The bound is per node; the
nodes of one costmap are correlated, so the honest sample size lies between `costmaps`
and `nodes`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Literal

from pydantic import ConfigDict, Field, ValidationError, model_validator

from schemas.base import StrictModel, describe_problems

Split = Literal["val", "all"]


class MarginError(ValueError):
    """A manifest `margin` object that does not validate."""


class _Finite(StrictModel):
    """A certificate holds numbers only: no NaN or infinity."""

    model_config = ConfigDict(allow_inf_nan=False)


class MarginSamples(_Finite):
    """Where the calibration samples came from."""

    store: str = Field(description="the dataset store's URI")
    spec_hash: str | None = Field(default=None, description="the store's spec hash")
    split: Split = Field(description="val: the checkpoint's validation costmaps; all: every sample of the store")
    observations: int = Field(ge=1, description="samples (observations, augmented copies included)")


class SafetyMargin(_Finite):
    """δ and its certificate (see the module docstring)."""

    delta: float = Field(ge=0, description="metres subtracted from h: the filter uses h − δ")
    epsilon: float = Field(gt=0, lt=1, description="the false-safe rate the bound must not exceed")
    confidence: float = Field(gt=0, lt=1, description="of the one-sided Clopper-Pearson upper bound")
    nodes: int = Field(ge=1, description="patch nodes with V ≤ 0 (the bound's n)")
    false_safe: int = Field(ge=0, description="of them with h − δ > 0 (the bound's k)")
    upper_bound: float = Field(ge=0, le=1, description="Clopper-Pearson upper bound on the false-safe rate, ≤ epsilon")
    costmaps: int = Field(ge=1, description="source costmaps the nodes came from (they are correlated within one)")
    samples: MarginSamples

    @model_validator(mode="after")
    def _a_certificate(self) -> SafetyMargin:
        if self.false_safe > self.nodes:
            raise ValueError(f"false_safe = {self.false_safe} must be <= nodes = {self.nodes}")
        if self.upper_bound > self.epsilon:
            raise ValueError(f"upper_bound = {self.upper_bound} exceeds epsilon = {self.epsilon}: nothing is certified")
        return self


def manifest_margin(manifest: Mapping[str, Any]) -> SafetyMargin | None:
    """The manifest's margin (None where it has none: δ = 0), or MarginError in one line."""
    entry = manifest.get("margin")
    if entry is None:
        return None
    try:
        return SafetyMargin.model_validate(entry)
    except ValidationError as error:
        problems = "; ".join(describe_problems(error, SafetyMargin))
        raise MarginError(f"the checkpoint's manifest has a bad margin ({problems})") from None

