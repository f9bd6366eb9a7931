"""The calibrated safety margin δ of a checkpoint: the manifest's `margin` object.

`orncbf train` (at the end) and `orncbf calibrate` write it (`orncbf.training.calibration`);
the model server shows it in `GET /v1/model` (`schemas.serving.ModelInfo` takes this type
as it is: pydantic reads its fields, and the docstrings under them, for the OpenAPI schema,
and constructing it runs the checks here) and puts `margin = delta` into every weights
payload, whose runtime then returns h − δ. A manifest without it means δ = 0.

The certificate: at the patch nodes of the held-out samples with V ≤ 0, h − δ > 0 at
`false_safe` of `nodes`; `upper_bound` is the one-sided Clopper-Pearson bound at
`confidence` on that false-safe rate, and it is ≤ `epsilon`. The bound is per node; the
nodes of one costmap are correlated, so the honest sample size lies between `costmaps`
and `nodes`.

Types are checked where JSON comes in (`from_dict`); what makes the numbers a certificate
is checked on construction (`__post_init__`), whoever constructs it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Literal, TypeVar, get_args

from orncbf.checkpoints.records import ManifestError, integer, mapping, number, optional_text, text

Split = Literal["val", "all"]
SPLITS: tuple[Split, ...] = get_args(Split)
Record = TypeVar("Record")


class MarginError(ManifestError):
    """A manifest `margin` object that does not hold a certificate."""


@dataclass(frozen=True, kw_only=True)
class MarginSamples:
    """Where the calibration samples came from."""

    store: str
    """the dataset store's URI"""
    spec_hash: str | None = None
    """the store's spec hash"""
    split: Split
    """val: the checkpoint's validation costmaps; all: every sample of the store"""
    observations: int
    """samples (observations, augmented copies included), >= 1"""

    def __post_init__(self) -> None:
        if self.split not in SPLITS:
            raise MarginError(f"split = {self.split!r:.40} must be one of {list(SPLITS)}")
        _at_least("observations", self.observations, 1)

    @classmethod
    def from_dict(cls, value: Any, where: str = "margin.samples") -> MarginSamples:
        record = _fields_of(cls, value, where)
        store = text(record.get("store"), f"{where}.store", "the dataset store's URI")
        spec_hash = optional_text(record.get("spec_hash"), f"{where}.spec_hash")
        observations = integer(record.get("observations"), f"{where}.observations")
        split = record.get("split")
        return _checked(where, cls, store=store, spec_hash=spec_hash, split=split, observations=observations)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, kw_only=True)
class SafetyMargin:
    """δ and its certificate (see the module docstring)."""

    delta: float
    """metres subtracted from h: the filter uses h − δ; >= 0"""
    epsilon: float
    """the false-safe rate the bound must not exceed; in (0, 1)"""
    confidence: float
    """of the one-sided Clopper-Pearson upper bound; in (0, 1)"""
    nodes: int
    """patch nodes with V ≤ 0 (the bound's n), >= 1"""
    false_safe: int
    """of them with h − δ > 0 (the bound's k), in [0, nodes]"""
    upper_bound: float
    """Clopper-Pearson upper bound on the false-safe rate, in [0, epsilon]"""
    costmaps: int
    """source costmaps the nodes came from (they are correlated within one), >= 1"""
    samples: MarginSamples
    min_delta: float = 0.0
    """the least δ the run asked for (the train spec's `calibration.min_delta`); delta >= it"""
    certified_delta: float | None = None
    """the smallest δ whose bound is <= epsilon, <= delta; None: delta itself (manifests before min_delta)"""

    def __post_init__(self) -> None:
        for name in ("delta", "epsilon", "confidence", "upper_bound"):
            if not math.isfinite(getattr(self, name)):
                raise MarginError(f"{name} = {getattr(self, name)!r} must be a finite number")
        _at_least("delta", self.delta, 0)
        if not (math.isfinite(self.min_delta) and 0 <= self.min_delta <= self.delta):
            raise MarginError(f"min_delta = {self.min_delta!r} must be a finite number in [0, delta = {self.delta}]")
        if self.certified_delta is not None and not (
            math.isfinite(self.certified_delta) and 0 <= self.certified_delta <= self.delta
        ):
            raise MarginError(
                f"certified_delta = {self.certified_delta!r} must be a finite number in [0, delta = {self.delta}]"
            )
        for name in ("epsilon", "confidence"):
            if not 0 < getattr(self, name) < 1:
                raise MarginError(f"{name} = {getattr(self, name)!r} must lie strictly between 0 and 1")
        _at_least("nodes", self.nodes, 1)
        _at_least("costmaps", self.costmaps, 1)
        _at_least("false_safe", self.false_safe, 0)
        if self.false_safe > self.nodes:
            raise MarginError(f"false_safe = {self.false_safe} must be <= nodes = {self.nodes}")
        _at_least("upper_bound", self.upper_bound, 0)
        if self.upper_bound > self.epsilon:
            raise MarginError(
                f"upper_bound = {self.upper_bound} exceeds epsilon = {self.epsilon}: nothing is certified"
            )

    @classmethod
    def from_dict(cls, value: Any, where: str = "margin") -> SafetyMargin:
        """The margin of a JSON object; a malformed one is refused naming the field (`MarginError`)."""
        record = _fields_of(cls, value, where)
        numbers = {name: number(record.get(name), f"{where}.{name}") for name in FLOATS}
        counts = {name: integer(record.get(name), f"{where}.{name}") for name in COUNTS}
        samples = MarginSamples.from_dict(record.get("samples"), f"{where}.samples")
        # optional: manifests written before the floor existed have neither
        floor = number(record["min_delta"], f"{where}.min_delta") if "min_delta" in record else 0.0
        certified = record.get("certified_delta")
        certified = None if certified is None else number(certified, f"{where}.certified_delta")
        return _checked(where, cls, **numbers, **counts, samples=samples, min_delta=floor, certified_delta=certified)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # the fields in their order, `samples` as its own object


FLOATS = ("delta", "epsilon", "confidence", "upper_bound")
COUNTS = ("nodes", "false_safe", "costmaps")


def manifest_margin(manifest: Mapping[str, Any]) -> SafetyMargin | None:
    """The `margin` of a manifest or of a server's /v1/model (None where it has none: δ = 0),
    or `MarginError` in one line."""
    entry = manifest.get("margin")
    if entry is None:
        return None
    try:
        return SafetyMargin.from_dict(entry)
    except ManifestError as error:
        raise MarginError(f"bad margin ({error})") from None


def _fields_of(record: type, value: Any, where: str) -> Mapping[str, Any]:
    """`value` as a JSON object holding no field `record` does not have."""
    found = mapping(value, where, "an object")
    names = sorted(f.name for f in fields(record))
    unknown = sorted(str(key) for key in found if key not in names)
    if unknown:
        raise MarginError(f"{where}: unknown field {unknown[0]!r}; accepted: {names}")
    return found


def _checked(where: str, record: type[Record], **values: Any) -> Record:
    """`record(**values)`, its check's message placed under `where`."""
    try:
        return record(**values)
    except MarginError as error:
        raise MarginError(f"{where}.{error}") from None


def _at_least(name: str, value: float, minimum: float) -> None:
    if not value >= minimum:
        raise MarginError(f"{name} = {value!r} must be >= {minimum}")
