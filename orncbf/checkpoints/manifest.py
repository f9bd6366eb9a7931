"""The checkpoint manifest (`manifest.json`), typed: what a writer records about its model
(`TrainingRecord`) and what writing adds (`CheckpointManifest`).

    {"format": "orncbf.checkpoint/v1",
     "model": ModelConfig.to_dict(), "variant": "orn" | "on",
     "dynamics": {name, parameters}, "grid": {state_names, periodic, patch_shape, patch_coordinates},
     "observation": {shape: [nx, ny], resolution, origin, convention}, "sdf": {the SDF convention},
     "dataset": {uri, spec_hash, samples, train_samples, validation_samples, split: {by, val_fraction, seed}} | null,
     "train_spec": {the train spec} | null, "epoch": int | null, "metrics": {the epoch's record},
     "margin": {the calibrated δ, `margin.SafetyMargin`}       optional: absent means δ = 0
     "untrained": true, "seed": int                             untrained checkpoints only
     "package_versions": {...}, "created": ISO 8601 time,
     "files": {name: {sha256, bytes}}, "manifest_sha256": sha256 of the canonical JSON without this key}

Readers convert once, at the edge: `parse_manifest` takes the bytes of a file (JSON, the
format, the manifest's own hash, then every field) and everything past it uses the typed
object. Writers build a `TrainingRecord`; `write_checkpoint` seals it with the model
arguments, the files, the versions, the time and the hash (`CheckpointManifest.sealed`).

Versions. `format` names the version; `READABLE_FORMATS` are those `from_dict` accepts and
`to_dict` writes the current one (`FORMAT`). A field added within a version is optional,
its default the old behaviour: a manifest written before calibration existed has no
`margin` and loads with δ = 0. Top-level keys this version does not know are kept
verbatim (`extra`), so rewriting a newer manifest (`update_manifest`) does not drop them.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

from orncbf.checkpoints.format import FORMAT, WEIGHTS, CheckpointError, canonical_json, sha256
from orncbf.checkpoints.margin import SafetyMargin, manifest_margin
from orncbf.checkpoints.records import (
    DatasetRecord,
    FileRecord,
    GeometryRecord,
    ManifestError,
    file_map,
    integer,
    mapping,
)
from orncbf.model import ModelConfig, ModelConfigError

READABLE_FORMATS = (FORMAT,)
_RECORDED = ("dynamics", "grid", "observation", "sdf", "dataset", "train_spec", "epoch", "metrics", "margin")
_SEALED = ("format", "model", "variant", "package_versions", "created", "files", "manifest_sha256")
KNOWN_KEYS = frozenset((*_RECORDED, *_SEALED, "untrained", "seed"))


@dataclass(frozen=True, kw_only=True)
class TrainingRecord:
    """What the writer of a checkpoint says about its model."""

    geometry: GeometryRecord
    dataset: DatasetRecord | None = None  # None: not trained on a store (an untrained checkpoint)
    train_spec: Mapping[str, Any] | None = None  # the train spec as JSON (`schemas.train.TrainSpec`)
    epoch: int | None = None
    metrics: Mapping[str, Any] = field(default_factory=dict)  # the epoch's record (`orncbf.training.loop`)
    margin: SafetyMargin | None = None  # None: never calibrated, δ = 0
    untrained: bool = False  # randomly initialised: h is no safety certificate
    seed: int | None = None  # of an untrained checkpoint's initialisation
    extra: Mapping[str, Any] = field(default_factory=dict)  # top-level keys this version does not know

    @property
    def delta(self) -> float:
        """δ (m) the runtime subtracts from h; 0 where the checkpoint was never calibrated."""
        return 0.0 if self.margin is None else self.margin.delta

    def to_dict(self) -> dict[str, Any]:
        record: dict[str, Any] = {
            **copy.deepcopy(dict(self.extra)),
            **self.geometry.to_dict(),
            "dataset": None if self.dataset is None else self.dataset.to_dict(),
            "train_spec": None if self.train_spec is None else copy.deepcopy(dict(self.train_spec)),
            "epoch": self.epoch,
            "metrics": copy.deepcopy(dict(self.metrics)),
        }
        if self.margin is not None:
            record["margin"] = self.margin.to_dict()
        if self.untrained:
            record["untrained"] = True
        if self.seed is not None:
            record["seed"] = self.seed
        return record


@dataclass(frozen=True, kw_only=True)
class CheckpointManifest(TrainingRecord):
    """A checkpoint's verified manifest: the writer's record, the model arguments, the files."""

    model: ModelConfig
    files: Mapping[str, FileRecord]  # every file of the checkpoint but the manifest
    created: str  # ISO 8601, UTC
    package_versions: Mapping[str, str]
    manifest_sha256: str  # the checkpoint's id
    format: str = FORMAT  # the version it was read as

    @property
    def variant(self) -> str:
        return self.model.variant

    @classmethod
    def sealed(
        cls,
        record: TrainingRecord,
        *,
        model: ModelConfig,
        files: Mapping[str, FileRecord],
        created: str,
        package_versions: Mapping[str, str],
    ) -> CheckpointManifest:
        """`record` (only its `TrainingRecord` fields) with what writing adds, and the hash of it all."""
        recorded = {f.name: getattr(record, f.name) for f in fields(TrainingRecord)}
        unsealed = cls(
            **recorded,
            model=model,
            files=dict(files),
            created=created,
            package_versions=dict(package_versions),
            manifest_sha256="",
        )
        return unsealed.resealed()

    def resealed(self, **changes: Any) -> CheckpointManifest:
        """This manifest with `changes` to its fields (the current format) and its hash recomputed."""
        changed = replace(self, **changes, format=FORMAT, manifest_sha256="")
        return replace(changed, manifest_sha256=manifest_sha256(changed.to_dict()))

    def to_dict(self) -> dict[str, Any]:
        return {
            **super().to_dict(),
            "format": FORMAT,
            "model": self.model.to_dict(),
            "variant": self.model.variant,
            "package_versions": dict(self.package_versions),
            "created": self.created,
            "files": {name: listed.to_dict() for name, listed in self.files.items()},
            "manifest_sha256": self.manifest_sha256,
        }

    @classmethod
    def from_dict(cls, record: Any, where: str = "manifest") -> CheckpointManifest:
        """The typed manifest of a JSON object; a malformed one is refused with the field named.
        The manifest's own hash is not checked here (`parse_manifest` does, on the file's bytes)."""
        check_format(record, where)
        try:
            return cls._from_dict(record)
        except CheckpointError as error:
            raise ManifestError(f"{where}: {error}") from None

    @classmethod
    def _from_dict(cls, record: Mapping[str, Any]) -> CheckpointManifest:
        try:
            model = ModelConfig.from_dict(dict(mapping(record.get("model"), "model", "the model arguments")))
        except ModelConfigError as error:
            raise ManifestError(f"bad model arguments: {error}") from None
        variant = record.get("variant", model.variant)
        if variant != model.variant:
            raise ManifestError(f"variant = {variant!r:.40} is not the model's variant {model.variant!r}")
        train_spec = record.get("train_spec")
        epoch, seed, created = record.get("epoch"), record.get("seed"), record.get("created")
        untrained = record.get("untrained", False)
        if not isinstance(untrained, bool):
            raise ManifestError(f"untrained = {untrained!r:.40} must be true or false")
        if not isinstance(created, str):
            raise ManifestError(f"created = {created!r:.40} must be the ISO 8601 time the checkpoint was written")
        versions = mapping(record.get("package_versions"), "package_versions", "{package: version}")
        digest = record.get("manifest_sha256")
        if not isinstance(digest, str):
            raise ManifestError(f"manifest_sha256 = {digest!r:.40} must be the manifest's sha256")
        return cls(
            geometry=GeometryRecord.from_dict(record),
            dataset=None if record.get("dataset") is None else DatasetRecord.from_dict(record["dataset"]),
            train_spec=None if train_spec is None else dict(mapping(train_spec, "train_spec", "the train spec")),
            epoch=None if epoch is None else integer(epoch, "epoch", minimum=0),
            metrics=dict(mapping(record.get("metrics", {}), "metrics", "the epoch's metrics")),
            margin=manifest_margin(record),
            untrained=untrained,
            seed=None if seed is None else integer(seed, "seed"),
            extra={key: value for key, value in record.items() if key not in KNOWN_KEYS},
            model=model,
            files=file_map(record.get("files"), WEIGHTS),
            created=created,
            package_versions={str(k): str(v) for k, v in versions.items()},
            manifest_sha256=digest,
            format=str(record["format"]),
        )


def check_format(record: Any, where: str) -> None:
    """Refuse what is not an orncbf checkpoint manifest of a version this code reads."""
    if not isinstance(record, Mapping) or record.get("format") not in READABLE_FORMATS:
        found = record.get("format") if isinstance(record, Mapping) else type(record).__name__
        raise CheckpointError(f"{where}: format {found!r}, expected {FORMAT!r}")


def manifest_sha256(record: Mapping[str, Any]) -> str:
    """The hash a manifest records of itself: over its canonical JSON without `manifest_sha256`."""
    return sha256(canonical_json({key: value for key, value in record.items() if key != "manifest_sha256"}))


def parse_manifest(data: bytes, where: str) -> CheckpointManifest:
    """The verified, typed manifest from the bytes of `manifest.json` (read from `where`):
    valid JSON, a readable format, its own hash, then every field."""
    if not data:
        raise CheckpointError(f"{where}: empty (not a checkpoint manifest)")
    try:
        record = json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise CheckpointError(f"{where}: not valid JSON ({error}); the checkpoint is damaged") from None
    check_format(record, where)
    if record.get("manifest_sha256") != manifest_sha256(record):
        raise CheckpointError(f"{where}: its contents do not match manifest_sha256 (it was edited)")
    return CheckpointManifest.from_dict(record, where)
