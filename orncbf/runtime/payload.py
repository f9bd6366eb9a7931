"""The main-network weights payload ("orncbf.main_network/v1", `orncbf.runtime.payload_format`):
parse and validate (numpy only).

The model server returns this JSON-able dict for one observation and the robot
consumes it as is:

    {"format": "orncbf.main_network/v1", "variant": "orn" | "on",
     "state_names": [n names],
     "input": {"offset": [n], "scale": [n], "periodic": [n bools]},
     "layers": [{"weight": (out, in) nested lists, "bias": [out]}, ...],   # nn.Linear layout
     "activation": "sine", "output": "softplus" | "linear",
     "sdf": {"values": (H, W) nested lists indexed [ix, iy], "resolution": r, "origin": [x0, y0]},
     "margin": δ}                                                          # optional, metres, default 0

The runtime returns h − δ (the checkpoint's calibrated safety margin, `orncbf.checkpoints.margin`);
δ ≥ 0 keeps the ORN guarantee, h − δ ≤ d̂ − softplus(z) ≤ d̂, and ∇h is unchanged.

Keys beyond these (a checkpoint id, say) are ignored, so a server response can be
passed straight in. Every problem raises `PayloadError` naming the field, what it
holds and what is accepted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from orncbf.runtime.payload_format import ACTIVATION, FORMAT, OUTPUT_OF_VARIANT, OUTPUTS


class PayloadError(ValueError):
    """A weights payload that does not describe a main network this runtime can evaluate."""


@dataclass(frozen=True)
class SDFGrid:
    """The discretized SDF d̄ at cell centres; node (i, j) at origin + (i + ½, j + ½)·resolution."""

    values: np.ndarray  # (H, W) float64, indexed [ix, iy]
    resolution: float
    origin: tuple[float, float]  # the costmap's lower-left corner, metres


@dataclass(frozen=True)
class MainNetworkWeights:
    """A validated payload as float64 arrays."""

    variant: str
    state_names: tuple[str, ...]
    offset: np.ndarray  # (n,)
    scale: np.ndarray  # (n,)
    periodic: tuple[bool, ...]  # (n,)
    layers: tuple[tuple[np.ndarray, np.ndarray], ...]  # (weight (out, in), bias (out,)) per nn.Linear
    sdf: SDFGrid | None  # required by "orn", optional for "on"
    margin: float = 0.0  # δ ≥ 0, subtracted from h

    @property
    def state_dim(self) -> int:
        return len(self.state_names)

    @property
    def feature_dim(self) -> int:
        """Inputs of the first layer: 1 per non-periodic dim, (cos, sin) per periodic dim."""
        return self.state_dim + sum(self.periodic)


def parse_payload(payload: Mapping[str, Any]) -> MainNetworkWeights:
    """Validate `payload` against the v1 format and convert it to arrays."""
    if not isinstance(payload, Mapping):
        raise PayloadError(f"payload must be a mapping (a JSON object), got {type(payload).__name__}")
    _expect_choice(payload, "format", (FORMAT,))
    variant = _expect_choice(payload, "variant", tuple(OUTPUT_OF_VARIANT))
    _expect_choice(payload, "activation", (ACTIVATION,))
    output = _expect_choice(payload, "output", OUTPUTS)
    if output != OUTPUT_OF_VARIANT[variant]:
        raise PayloadError(f"payload.output is {output!r} but variant {variant!r} needs {OUTPUT_OF_VARIANT[variant]!r}")

    names = payload.get("state_names")
    if not isinstance(names, list | tuple) or not names or not all(isinstance(s, str) for s in names):
        raise PayloadError(f"payload.state_names must be a non-empty list of strings, got {names!r}")
    n = len(names)
    if variant == "orn" and n < 2:
        raise PayloadError(f"payload.state_names must start with (px, py) for variant 'orn', got {list(names)}")

    features = _expect_mapping(payload, "input")
    offset = _array(features.get("offset"), "payload.input.offset", (n,))
    scale = _array(features.get("scale"), "payload.input.scale", (n,))
    periodic = features.get("periodic")
    if not isinstance(periodic, list | tuple) or len(periodic) != n or not all(isinstance(p, bool) for p in periodic):
        raise PayloadError(f"payload.input.periodic must be a list of {n} booleans (one per state), got {periodic!r}")
    if variant == "orn" and any(periodic[:2]):
        raise PayloadError(f"payload.input.periodic must be false for px, py, got {list(periodic)}")

    layers = _layers(payload.get("layers"), n + sum(periodic))
    sdf = payload.get("sdf")
    if sdf is None and variant == "orn":
        raise PayloadError("payload.sdf is required for variant 'orn' (h = d̂ − softplus(z))")
    return MainNetworkWeights(
        variant=variant,
        state_names=tuple(names),
        offset=offset,
        scale=scale,
        periodic=tuple(periodic),
        layers=layers,
        sdf=None if sdf is None else _sdf_grid(sdf),
        margin=_margin(payload.get("margin")),
    )


def _margin(margin: Any) -> float:
    if margin is None:  # an uncalibrated checkpoint
        return 0.0
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not 0 <= margin < math.inf:
        raise PayloadError(f"payload.margin must be a finite number >= 0 (metres subtracted from h), got {margin!r}")
    return float(margin)


def _layers(layers: Any, feature_dim: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    if not isinstance(layers, list | tuple) or not layers:
        raise PayloadError(f"payload.layers must be a non-empty list of {{weight, bias}} objects, got {layers!r:.80}")
    parsed = []
    fan_in = feature_dim
    for k, layer in enumerate(layers):
        label = f"payload.layers[{k}]"
        if not isinstance(layer, Mapping):
            raise PayloadError(f"{label} must be an object with 'weight' and 'bias', got {type(layer).__name__}")
        weight = _array(layer.get("weight"), f"{label}.weight", None, ndim=2)
        last = k == len(layers) - 1
        fan_out = 1 if last else weight.shape[0]
        expected = (fan_out, fan_in)
        if weight.shape != expected:
            why = "the last layer has one output" if last else "in = the previous layer's out"
            raise PayloadError(f"{label}.weight must have shape (out, in) = {expected} ({why}), got {weight.shape}")
        bias = _array(layer.get("bias"), f"{label}.bias", (fan_out,))
        parsed.append((weight, bias))
        fan_in = fan_out
    return tuple(parsed)


def _sdf_grid(sdf: Any) -> SDFGrid:
    if not isinstance(sdf, Mapping):
        raise PayloadError(f"payload.sdf must be an object with values, resolution, origin, got {type(sdf).__name__}")
    values = _array(sdf.get("values"), "payload.sdf.values", None, ndim=2)
    if min(values.shape) < 2:
        raise PayloadError(f"payload.sdf.values must be an (H, W) grid with H, W >= 2, got shape {values.shape}")
    resolution = sdf.get("resolution")
    if isinstance(resolution, bool) or not isinstance(resolution, int | float) or not 0 < resolution < math.inf:
        raise PayloadError(f"payload.sdf.resolution must be a finite number > 0 (metres per cell), got {resolution!r}")
    x0, y0 = _array(sdf.get("origin"), "payload.sdf.origin", (2,)).tolist()
    return SDFGrid(values=values, resolution=float(resolution), origin=(x0, y0))


def _expect_choice(payload: Mapping[str, Any], key: str, accepted: tuple[str, ...]) -> str:
    value = payload.get(key)
    if value not in accepted:
        raise PayloadError(f"payload.{key} must be one of {list(accepted)}, got {value!r}")
    return str(value)


def _expect_mapping(payload: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = payload.get(key)
    if not isinstance(value, Mapping):
        raise PayloadError(f"payload.{key} must be an object, got {value!r:.80}")
    return value


def _array(value: Any, label: str, shape: tuple[int, ...] | None, ndim: int | None = None) -> np.ndarray:
    """A finite float64 array of `shape` (or of `ndim` dimensions)."""
    if value is None or isinstance(value, str | bytes | Mapping):
        raise PayloadError(f"{label} must be a (nested) list of numbers, got {value!r:.80}")
    try:
        raw = np.asarray(value)
    except ValueError:  # ragged nesting
        raw = np.asarray(None)
    if raw.dtype.kind not in "biuf":
        raise PayloadError(f"{label} must be a rectangular (nested) list of numbers, got {value!r:.80}")
    array = raw.astype(np.float64)
    if shape is not None and array.shape != shape:
        raise PayloadError(f"{label} must have shape {shape}, got {array.shape}")
    if ndim is not None and array.ndim != ndim:
        raise PayloadError(f"{label} must be a {ndim}-D array, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise PayloadError(f"{label} must be finite (no NaN or infinity)")
    return array
