"""The records a checkpoint manifest is made of, typed: the robot, the patch, the observation
frame, the dataset and the listed files (no torch: the evaluation and the server's
client side read them without a model).

Each record converts from its JSON object once (`from_dict`, refusing a malformed one
with a `ManifestError` that names the field, the value and what is accepted) and back
(`to_dict`); `orncbf.checkpoints.manifest` assembles them.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from orncbf.checkpoints.format import SHA256, CheckpointError, check_file_name


class ManifestError(CheckpointError):
    """A manifest field that is missing or does not hold what the format says."""


@dataclass(frozen=True)
class DynamicsRecord:
    """The robot: a registered dynamics name (or an import path) and its parameters."""

    name: str
    parameters: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, value: Any, where: str = "dynamics") -> DynamicsRecord:
        record = mapping(value, where, "{name, parameters}")
        name = text(record.get("name"), f"{where}.name", "a dynamics name such as 'dubins_car'")
        parameters = record.get("parameters")
        return cls(name, {} if parameters is None else dict(mapping(parameters, f"{where}.parameters")))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "parameters": copy.deepcopy(dict(self.parameters))}


@dataclass(frozen=True)
class GridRecord:
    """The training patch: its states, which are periodic, and its nodes per state."""

    state_names: tuple[str, ...]
    periodic: tuple[bool, ...]
    patch_shape: tuple[int, ...]
    patch_coordinates: tuple[tuple[float, ...], ...]

    @classmethod
    def from_dict(cls, value: Any, where: str = "grid") -> GridRecord:
        record = mapping(value, where, "{state_names, periodic, patch_shape, patch_coordinates}")
        names = sequence(record.get("state_names"), f"{where}.state_names", "a non-empty list of state names")
        if not names or not all(isinstance(n, str) for n in names):
            raise ManifestError(f"{where}.state_names = {names!r:.80} must be a non-empty list of state names")
        n = len(names)
        periodic = sequence(record.get("periodic"), f"{where}.periodic", f"a list of {n} booleans")
        if len(periodic) != n or not all(isinstance(p, bool) for p in periodic):
            raise ManifestError(f"{where}.periodic = {periodic!r:.80} must be a list of {n} booleans")
        shape = sequence(record.get("patch_shape"), f"{where}.patch_shape", f"a list of {n} node counts")
        if len(shape) != n or not all(is_integer(s) and s >= 1 for s in shape):
            raise ManifestError(f"{where}.patch_shape = {shape!r:.80} must be a list of {n} node counts >= 1")
        nodes = sequence(record.get("patch_coordinates"), f"{where}.patch_coordinates", f"{n} lists of nodes")
        if len(nodes) != n:
            raise ManifestError(f"{where}.patch_coordinates must hold {n} lists of nodes, got {len(nodes)}")
        coordinates = tuple(numbers(c, f"{where}.patch_coordinates[{d}]", shape[d]) for d, c in enumerate(nodes))
        return cls(tuple(names), tuple(periodic), tuple(int(s) for s in shape), coordinates)

    def to_dict(self) -> dict[str, Any]:
        return {
            "state_names": list(self.state_names),
            "periodic": list(self.periodic),
            "patch_shape": list(self.patch_shape),
            "patch_coordinates": [list(c) for c in self.patch_coordinates],
        }


@dataclass(frozen=True)
class ObservationRecord:
    """The grids the model observes: cells (nx, ny), metres per cell, the robot-centred
    frame's lower-left corner, and the convention in words."""

    shape: tuple[int, int]
    resolution: float
    origin: tuple[float, float]
    convention: str = ""

    @classmethod
    def from_dict(cls, value: Any, where: str = "observation") -> ObservationRecord:
        record = mapping(value, where, "{shape: [nx, ny], resolution > 0, origin, convention}")
        shape = record.get("shape")
        if not (isinstance(shape, list | tuple) and len(shape) == 2 and all(is_integer(c) and c >= 2 for c in shape)):
            raise ManifestError(f"{where}.shape = {shape!r:.80} must be [nx, ny], two cell counts >= 2")
        resolution = number(record.get("resolution"), f"{where}.resolution")
        if not resolution > 0:
            raise ManifestError(f"{where}.resolution = {resolution!r} must be > 0 (metres per cell)")
        nx, ny = int(shape[0]), int(shape[1])
        origin = record.get("origin")
        if origin is None:  # the robot-centred convention: the lower-left corner at (−nx·r/2, −ny·r/2)
            x0, y0 = -nx * resolution / 2, -ny * resolution / 2
        else:
            x0, y0 = numbers(origin, f"{where}.origin", 2)
        convention = record.get("convention", "")
        if not isinstance(convention, str):
            raise ManifestError(f"{where}.convention = {convention!r:.80} must be a string")
        return cls((nx, ny), resolution, (x0, y0), convention)

    def to_dict(self) -> dict[str, Any]:
        return {
            "shape": list(self.shape),
            "resolution": self.resolution,
            "origin": list(self.origin),
            "convention": self.convention,
        }


@dataclass(frozen=True)
class GeometryRecord:
    """What a model was trained for: the robot, the patch, the observation, the SDF convention."""

    dynamics: DynamicsRecord
    grid: GridRecord
    observation: ObservationRecord
    sdf: Mapping[str, Any]  # the SDF convention, in words and numbers (read by people, not code)

    @classmethod
    def from_dict(cls, record: Mapping[str, Any]) -> GeometryRecord:
        """From the manifest's top-level `dynamics`, `grid`, `observation` and `sdf`."""
        return cls(
            DynamicsRecord.from_dict(record.get("dynamics")),
            GridRecord.from_dict(record.get("grid")),
            ObservationRecord.from_dict(record.get("observation")),
            dict(mapping(record.get("sdf"), "sdf", "the SDF convention")),
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "dynamics": self.dynamics.to_dict(),
            "grid": self.grid.to_dict(),
            "observation": self.observation.to_dict(),
            "sdf": copy.deepcopy(dict(self.sdf)),
        }


@dataclass(frozen=True)
class SplitRecord:
    """How the store's samples were divided: by source costmap, `val_fraction` held out, seeded."""

    by: str
    val_fraction: float
    seed: int

    @classmethod
    def from_dict(cls, value: Any, where: str = "dataset.split") -> SplitRecord:
        record = mapping(value, where, "{by, val_fraction, seed}")
        by = record.get("by", "source_index")
        if not isinstance(by, str):
            raise ManifestError(f"{where}.by = {by!r:.80} must be a string")
        fraction = number(record.get("val_fraction"), f"{where}.val_fraction")
        return cls(by, fraction, integer(record.get("seed"), f"{where}.seed"))

    def to_dict(self) -> dict[str, Any]:
        return {"by": self.by, "val_fraction": self.val_fraction, "seed": self.seed}


@dataclass(frozen=True)
class DatasetRecord:
    """The store a model was trained on (its URI and spec hash) and how it was split."""

    uri: str
    spec_hash: str | None = None
    samples: int | None = None
    train_samples: int | None = None
    validation_samples: int | None = None
    split: SplitRecord | None = None

    @classmethod
    def from_dict(cls, value: Any, where: str = "dataset") -> DatasetRecord:
        record = mapping(value, where, "{uri, spec_hash, samples, split, ...}")
        uri = text(record.get("uri"), f"{where}.uri", "the store's URI")
        spec_hash = optional_text(record.get("spec_hash"), f"{where}.spec_hash")
        counts = {
            key: None if record.get(key) is None else integer(record.get(key), f"{where}.{key}", minimum=0)
            for key in ("samples", "train_samples", "validation_samples")
        }
        split = None if record.get("split") is None else SplitRecord.from_dict(record["split"], f"{where}.split")
        return cls(uri, spec_hash, counts["samples"], counts["train_samples"], counts["validation_samples"], split)

    def to_dict(self) -> dict[str, Any]:
        record: dict[str, Any] = {"uri": self.uri, "spec_hash": self.spec_hash}
        for key in ("samples", "train_samples", "validation_samples"):
            if getattr(self, key) is not None:
                record[key] = getattr(self, key)
        if self.split is not None:
            record["split"] = self.split.to_dict()
        return record


@dataclass(frozen=True)
class FileRecord:
    """One file the manifest lists: its sha256 and its size."""

    sha256: str
    size: int  # bytes

    @classmethod
    def from_dict(cls, value: Any, where: str) -> FileRecord:
        record = mapping(value, where, "{sha256, bytes}")
        size, digest = integer(record.get("bytes"), f"{where}.bytes", minimum=0), record.get("sha256")
        if not isinstance(digest, str) or not SHA256.fullmatch(digest):
            raise ManifestError(f"{where}.sha256 = {digest!r:.80} must be 64 lowercase hex digits")
        return cls(digest, size)

    def to_dict(self) -> dict[str, Any]:
        return {"sha256": self.sha256, "bytes": self.size}


def file_map(value: Any, required: str, where: str = "files") -> dict[str, FileRecord]:
    """{name: FileRecord} of a manifest's `files`; names that could leave the checkpoint
    directory are refused, and `required` (the weights) must be listed."""
    record = mapping(value, where, "{file name: {sha256, bytes}}")
    files = {}
    for name, entry in record.items():
        check_file_name(name, where)
        files[name] = FileRecord.from_dict(entry, f"{where}[{name!r}]")
    if required not in files:
        raise ManifestError(f"{where} must list {required!r} with its sha256 and bytes; it lists {sorted(files)}")
    return files


# --- JSON values -----------------------------------------------------------------------


def mapping(value: Any, where: str, expected: str = "an object") -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ManifestError(f"{where} = {value!r:.80} must be {expected}")
    return value


def sequence(value: Any, where: str, expected: str) -> list[Any] | tuple[Any, ...]:
    if not isinstance(value, list | tuple):
        raise ManifestError(f"{where} = {value!r:.80} must be {expected}")
    return value


def text(value: Any, where: str, expected: str) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        raise ManifestError(f"{where} = {value!r:.80} must be {expected}")
    return value


def optional_text(value: Any, where: str) -> str | None:
    if value is not None and not isinstance(value, str):
        raise ManifestError(f"{where} = {value!r:.80} must be a string or null")
    return value


def is_integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def integer(value: Any, where: str, minimum: int | None = None) -> int:
    if not is_integer(value) or (minimum is not None and value < minimum):
        bound = "" if minimum is None else f" >= {minimum}"
        raise ManifestError(f"{where} = {value!r:.80} must be an int{bound}")
    return int(value)


def number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ManifestError(f"{where} = {value!r:.80} must be a finite number")
    return float(value)


def numbers(value: Any, where: str, length: int) -> tuple[float, ...]:
    items = sequence(value, where, f"a list of {length} numbers")
    if len(items) != length:
        raise ManifestError(f"{where} must hold {length} numbers, got {len(items)}")
    return tuple(number(v, f"{where}[{k}]") for k, v in enumerate(items))
