"""A training run from a store to `best` and `last` checkpoints (library side: no Ray).

`fit` runs on every worker of a run; rank 0 writes the log and the checkpoints. `last`
is written after every epoch with the optimizer state, so a run killed at any moment
resumes from the epoch after the last complete one, at that epoch's learning rate and
with the same data order (both are functions of the epoch); `best` is the epoch of
lowest validation loss.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from orncbf.checkpoints.format import PREVIOUS_SUFFIX, CheckpointError
from orncbf.checkpoints.load import load_training_state
from orncbf.checkpoints.manifest import CheckpointManifest, TrainingRecord
from orncbf.checkpoints.read import read_manifest, resolve_checkpoint
from orncbf.checkpoints.records import DatasetRecord, SplitRecord
from orncbf.checkpoints.training_state import TrainingState
from orncbf.checkpoints.weights import non_finite_tensors
from orncbf.checkpoints.write import write_checkpoint
from orncbf.losses import make_loss
from orncbf.model import CBFModel, HyperNetworkConfig, ModelConfig
from orncbf.training.batches import BatchSource, split_positions
from orncbf.training.calibration import CalibrationError, calibrate_run
from orncbf.training.collective import Collective, SingleProcess
from orncbf.training.compiled import CompileError, check_compilable, compile_training_forward
from orncbf.training.geometry import DatasetGeometry
from orncbf.training.held_samples import GIB
from orncbf.training.log import EpochLog
from orncbf.training.loop import NonFiniteLossError, StepConfig, epoch_record, train_epoch, validate
from orncbf.training.precision import PrecisionError, check_precision
from orncbf.training.schedule import learning_rate, make_adam, set_learning_rate

if TYPE_CHECKING:
    from orncbf.checkpoints.margin import SafetyMargin
    from orncbf.store import DatasetReader
    from schemas.train import TrainSpec

BEST, LAST = "best", "last"
# Fields of the train spec that do not change the weights computed, or change them only by
# rounding (device, precision); a resume may change them (calibration runs again at the end of
# every run).
RESUMABLE_CHANGES = ("num_workers", "device", "precision", "compile", "tensorboard", "calibration", "memory_gib")


class TrainingError(ValueError):
    """A run that cannot start or resume as asked."""


@dataclass(frozen=True)
class FitResult:
    records: list[dict[str, Any]]  # every epoch of the run, resumed ones included
    best: Path
    last: Path
    margin: SafetyMargin | None = None  # of best/ (or last/), where the spec asks for calibration
    calibration_error: str | None = None  # why the margin could not be certified


def model_config(spec: TrainSpec, geometry: DatasetGeometry) -> ModelConfig:
    """The model the spec asks for on this store's patch."""
    main_options = {k: v for k, v in spec.model.main.model_dump().items() if v is not None and k != "inputs"}
    hyper_options = {k: v for k, v in spec.model.hyper.model_dump().items() if v is not None}
    main = geometry.main_network_spec(spec.model.main.inputs, **main_options)
    return ModelConfig(spec.variant, main, HyperNetworkConfig(**hyper_options))


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise TrainingError("device = 'cuda' but torch sees no CUDA device; use 'cpu' or 'auto'")
    return torch.device(name)


def fit(
    spec: TrainSpec,
    reader: DatasetReader,
    out: str | Path,
    *,
    resume: bool = False,
    collective: Collective | None = None,
    device: torch.device | None = None,
    progress: bool = True,
    on_epoch: Callable[[dict[str, Any]], None] | None = None,
    allow_dynamics_import: bool = False,
    on_notice: Callable[[str], None] | None = None,
) -> FitResult:
    """Train `spec` on `reader` into `out` (`best/`, `last/`, `train_log.jsonl`).

    `on_epoch(record)` runs on every worker after each epoch's checkpoints are written;
    `on_notice(line)` hears what the run chose for itself (e.g. `compile: auto` training eagerly).
    """
    collective = collective or SingleProcess()
    device = device or resolve_device(spec.device)
    out = Path(out)
    plan = check_run(spec, reader, out, resume, allow_dynamics_import)
    geometry, train_positions, val_positions = plan.geometry, plan.train_positions, plan.val_positions
    try:
        precision = check_precision(spec.precision, device)
    except PrecisionError as error:
        raise TrainingError(str(error)) from None
    compiled, why_not = compile_choice(spec.compile, device, collective.world_size)
    if why_not and on_notice is not None and collective.rank == 0:
        on_notice(f"compile = auto: training eagerly, because {why_not}")
    torch.manual_seed(spec.seed)  # the same initial weights on every worker
    model = CBFModel(model_config(spec, geometry))
    model.hypernetwork.training_precision = precision
    # Fused Adam on CPUs only: on CUDA it wants its step counts on the device, which a resumed
    # optimizer state (loaded on the CPU, `_move_optimizer_state`) does not give it.
    fused = device.type == "cpu"
    optimizer = make_adam(model.parameters(), spec.optimizer.lr, spec.optimizer.weight_decay, fused=fused)
    start, best_loss = 0, math.inf
    if resume:
        checkpoint, state = load_training_state(resolve_checkpoint(out / LAST))
        model.load_state_dict(checkpoint.model.state_dict())
        optimizer.load_state_dict(state.optimizer)
        start, best_loss = state.epoch + 1, math.inf if state.best_val_loss is None else state.best_val_loss
    model.to(device)
    _move_optimizer_state(optimizer, device)
    if compiled:
        compile_training_forward(model)
    trained = collective.wrap(model)
    log = None
    if collective.rank == 0:
        log = EpochLog(out, resume_after_epoch=start - 1 if resume else None, tensorboard=spec.tensorboard)
    source = BatchSource(reader, geometry, collective.rank, collective.world_size, spec.points_per_sample)
    source.hold(np.concatenate([train_positions, val_positions]), spec.memory_gib * GIB)
    loss = make_loss(spec.loss.name, spec.loss.alpha, spec.loss.beta, spec.loss.false_safe_weight)
    step_config = StepConfig(loss=loss, geometry=geometry, collective=collective, device=device)
    run_record = _training_record(spec, reader, geometry, train_positions, val_positions)
    records: list[dict[str, Any]] = []
    try:
        for epoch in range(start, spec.epochs):
            began = time.perf_counter()
            lr = learning_rate(spec.optimizer.lr, spec.schedule.milestones, spec.schedule.gamma, epoch)
            set_learning_rate(optimizer, lr)
            steps = source.training_epoch(train_positions, spec.batch_size, spec.seed, epoch)
            show = progress and collective.rank == 0
            try:
                train_loss = train_epoch(
                    trained,
                    source,
                    steps,
                    optimizer=optimizer,
                    config=step_config,
                    description=f"epoch {epoch}",
                    progress=show,
                )
            except NonFiniteLossError as error:
                raise TrainingError(str(error)) from None
            validation = validate(
                model,
                source,
                val_positions,
                config=step_config,
                batch_size=spec.batch_size,
                seed=spec.seed,
                obstacle_points=spec.obstacle_points_per_sample,
            )
            seconds = time.perf_counter() - began
            samples = sum(len(s.positions) for s in steps)
            record = {**epoch_record(epoch, lr, train_loss, validation, seconds, samples), "precision": precision}
            records.append(record)
            if bad := non_finite_tensors(model.state_dict()):  # every worker holds the same weights
                raise TrainingError(
                    f"epoch {epoch}: the model's weights became non-finite in {bad[:5]}; no checkpoint "
                    "of this epoch is written (lower optimizer.lr)"
                )
            if collective.rank == 0:
                assert log is not None
                log.write(record)
                is_best = validation.loss < best_loss
                best_loss = min(best_loss, validation.loss) if math.isfinite(validation.loss) else best_loss
                recorded = replace(run_record, epoch=epoch, metrics=record)
                if is_best:
                    write_checkpoint(out / BEST, model, recorded)
                state = TrainingState(
                    epoch, lr, best_loss if math.isfinite(best_loss) else None, optimizer.state_dict()
                )
                write_checkpoint(out / LAST, model, recorded, state)
            collective.barrier()
            if on_epoch is not None:
                on_epoch(record)
    finally:
        if log is not None:
            log.close()
    margin, calibration_error = None, None
    if spec.calibration is not None and collective.rank == 0:
        try:
            margin = calibrate_run(
                [out / BEST, out / LAST],
                reader,
                spec.calibration.epsilon,
                spec.calibration.confidence,
                device,
                allow_dynamics_import,
                spec.calibration.min_delta,
            )
        except CalibrationError as error:  # the weights are fine; only the certificate is missing
            calibration_error = f"calibration: {error}; best/ and last/ were not calibrated now (δ = 0 where none)"
    collective.barrier()
    return FitResult(records, out / BEST, out / LAST, margin, calibration_error)


def compile_choice(setting: bool | str, device: torch.device, world_size: int) -> tuple[bool, str | None]:
    """Whether this run compiles, and why not where `auto` cannot: `true` must (refused in one
    line where it cannot), `auto` does where it can, `false` does not."""
    if setting is False:
        return False, None
    try:
        check_compilable(device, world_size)
    except CompileError as error:
        if setting is True:
            raise TrainingError(str(error)) from None
        return False, str(error)
    return True, None


@dataclass(frozen=True)
class RunPlan:
    geometry: DatasetGeometry
    train_positions: np.ndarray
    val_positions: np.ndarray


def check_run(
    spec: TrainSpec, reader: DatasetReader, out: Path, resume: bool, allow_dynamics_import: bool = False
) -> RunPlan:
    """Everything that can refuse a run, checked before any training (and before Ray starts):
    the store's geometry, the split, and `out` (empty, or a `last/` this spec can resume)."""
    geometry = DatasetGeometry.from_reader(reader, allow_dynamics_import)
    train_positions, val_positions = split_positions(reader, spec.val_fraction, spec.seed)
    model_config(spec, geometry)  # the model arguments are valid
    last = out / LAST
    has_last = last.exists() or last.with_name(LAST + PREVIOUS_SUFFIX).exists()
    if not resume and has_last:
        raise TrainingError(
            f"{out} already holds a checkpoint ({LAST}/); pass --resume to continue it or choose a new --out"
        )
    if resume:
        if not has_last:
            raise TrainingError(f"cannot resume: {out} holds no {LAST}/ checkpoint")
        try:
            _, manifest, _ = read_manifest(last)
        except CheckpointError as error:
            raise TrainingError(f"cannot resume from {last}: {error}") from None
        _check_resumable(last, manifest, spec, reader)
    return RunPlan(geometry, train_positions, val_positions)


def unresumable_changes(stored_spec: Mapping[str, Any], spec: TrainSpec) -> list[str]:
    """The fields in which `spec` differs from a checkpoint's stored train spec, less those
    a resume may change (`RESUMABLE_CHANGES`)."""
    given_spec = spec.model_dump(mode="json")
    return sorted(
        k for k in set(stored_spec) | set(given_spec)
        if k not in RESUMABLE_CHANGES and stored_spec.get(k) != given_spec.get(k)
    )  # fmt: skip


def _check_resumable(last: Path, manifest: CheckpointManifest, spec: TrainSpec, reader: DatasetReader) -> None:
    if manifest.train_spec is None or manifest.dataset is None:
        raise TrainingError(f"cannot resume {last}: it records no train spec and store (an untrained checkpoint)")
    stored_spec, given_spec = manifest.train_spec, spec.model_dump(mode="json")
    differing = unresumable_changes(stored_spec, spec)
    if differing:
        raise TrainingError(
            f"cannot resume {last}: the train spec differs in {differing} "
            f"(stored {[stored_spec.get(k) for k in differing]}, given {[given_spec.get(k) for k in differing]})"
        )
    stored_hash = manifest.dataset.spec_hash
    if stored_hash != reader.attributes["spec_hash"]:
        raise TrainingError(
            f"cannot resume {last}: it was trained on store spec {stored_hash}, "
            f"but {reader.uri!r} holds {reader.attributes['spec_hash']}"
        )


def _training_record(
    spec: TrainSpec, reader: DatasetReader, geometry: DatasetGeometry, train: Any, validation: Any
) -> TrainingRecord:
    """What every checkpoint of this run records (each epoch adds its number and metrics)."""
    return TrainingRecord(
        geometry=geometry.record(),
        dataset=DatasetRecord(
            uri=reader.uri,
            spec_hash=reader.attributes["spec_hash"],
            samples=len(reader),
            train_samples=len(train),
            validation_samples=len(validation),
            split=SplitRecord("source_index", spec.val_fraction, spec.seed),
        ),
        train_spec=spec.model_dump(mode="json"),
    )


def _move_optimizer_state(optimizer: torch.optim.Optimizer, device: torch.device) -> None:
    for entries in optimizer.state.values():
        for key, value in entries.items():
            if isinstance(value, torch.Tensor) and key != "step":
                entries[key] = value.to(device)
