"""The train spec: what `orncbf train` fits, with the paper's defaults (sec. V).

Adam at lr 1e-4, ×0.1 at epochs 85 and 95 of 100, batch 16, RWMSE with α = β = 1.
Epochs count from 0; the learning rate of epoch e is lr·gamma^#{milestones ≤ e}, as
`torch.optim.lr_scheduler.MultiStepLR` stepped once per epoch gives it.

`model` passes through to `orncbf.model.ModelConfig`: a field left out (None) takes the
library's default, so a spec states only what it changes. Range checks of the model's
own arguments happen when the model is built (their errors name the field).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from schemas.base import StrictModel
from schemas.spec_file import SpecError, validate_spec


class TrainSpecError(SpecError):
    """A train spec that does not validate; the message lists every problem."""

    kind = "train spec"


class LossSpec(StrictModel):
    """RWMSE w(V) = 1 + α·exp(−β·V²) (`orncbf.losses`), or plain MSE."""

    name: Literal["rwmse", "mse"] = "rwmse"
    alpha: float = Field(default=1.0, ge=0)
    beta: float = Field(default=1.0, gt=0, description="1/m²")
    false_safe_weight: float = Field(
        default=0.0, ge=0, description="extra weight λ on points with h > 0 where V ≤ 0 (rwmse only)"
    )


class OptimizerSpec(StrictModel):
    name: Literal["adam"] = "adam"
    lr: float = Field(default=1e-4, gt=0)
    weight_decay: float = Field(default=0.0, ge=0)


class ScheduleSpec(StrictModel):
    """Multi-step decay: the learning rate is multiplied by `gamma` at each milestone epoch."""

    milestones: tuple[int, ...] = (85, 95)
    gamma: float = Field(default=0.1, gt=0, le=1)

    @field_validator("milestones")
    @classmethod
    def _increasing(cls, milestones: tuple[int, ...]) -> tuple[int, ...]:
        if any(m < 1 for m in milestones) or list(milestones) != sorted(set(milestones)):
            raise ValueError(f"milestones {list(milestones)} must be strictly increasing epochs >= 1")
        return milestones


class HyperOptions(StrictModel):
    """`orncbf.model.HyperNetworkConfig` fields; None keeps the library default."""

    channels: tuple[int, ...] | None = None
    pooled_size: int | None = None
    latent_dim: int | None = None
    sdf_scale: float | None = None
    occupancy_channel: bool | None = None


class MainOptions(StrictModel):
    """The main network's widths and ω0 (None: library default), and its input featurisation:
    `normalised` maps θ to (cos θ, sin θ) and every other state onto [−1, 1] over the
    training patch; `raw` feeds the state as it is (the ablation)."""

    hidden: tuple[int, ...] | None = None
    omega_0: float | None = None
    inputs: Literal["normalised", "raw"] = "normalised"


class ModelOptions(StrictModel):
    main: MainOptions = MainOptions()
    hyper: HyperOptions = HyperOptions()


class CalibrationSpec(StrictModel):
    """The safety margin δ chosen at the end of training on the validation split
    (`orncbf.training.calibration`): the smallest δ ≥ 0 whose false-safe rate of h − δ at
    the patch nodes has a one-sided Clopper-Pearson upper bound at `confidence` ≤ `epsilon`,
    raised to `min_delta` where it is smaller."""

    epsilon: float = Field(default=0.01, gt=0, lt=1, description="the false-safe rate to certify")
    confidence: float = Field(default=0.95, gt=0, lt=1, description="of the Clopper-Pearson upper bound")
    min_delta: float = Field(
        default=0.0,
        ge=0,
        description="the least δ in metres: δ = max(the certified δ, min_delta). The certificate is per patch node; "
        "a closed loop that meets a new observation every 50 ms needs margin it does not see (docs/evaluation.md)",
    )


class TrainSpec(StrictModel):
    """One training run. `num_workers` > 1 runs Ray Train (the CLI's --workers overrides it)."""

    name: str = Field(default="orncbf", min_length=1)
    variant: Literal["orn", "on"] = "orn"
    loss: LossSpec = LossSpec()
    optimizer: OptimizerSpec = OptimizerSpec()
    schedule: ScheduleSpec = ScheduleSpec()
    epochs: int = Field(default=100, ge=1)
    batch_size: int = Field(default=16, ge=1, description="samples per optimizer step, over all workers")
    seed: int = Field(default=0, ge=0)
    val_fraction: float = Field(default=0.1, gt=0, lt=1, description="of the source costmaps")
    points_per_sample: int | None = Field(
        default=None, ge=1, description="patch points per sample and step, drawn at random; None: all of them"
    )
    obstacle_points_per_sample: int = Field(
        default=256, ge=0, description="random points inside occupied cells per validation sample (orn check)"
    )
    model: ModelOptions = ModelOptions()
    precision: Literal["float32", "bf16"] = Field(
        default="float32",
        description="of the hypernetwork's CNN while training: bf16 autocast (Θ, the main network and the loss "
        "stay float32), on a device with native bf16 only",
    )
    compile: bool | Literal["auto"] = Field(
        default=False,
        description="torch.compile the training forward (one process; on a CPU it needs a C++ compiler); "
        "a compile of 20-65 s per run and batch shape on this project's CPU. auto: where it can, eagerly "
        "(said on stderr) where it cannot",
    )
    calibration: CalibrationSpec | None = Field(
        default=CalibrationSpec(), description="the safety margin chosen after training; null: none (δ = 0)"
    )
    num_workers: int = Field(default=1, ge=1)
    memory_gib: float = Field(
        default=4.0,
        ge=0,
        description="hold the run's samples (sdf and value) in memory, read once, when they take at most this many "
        "GiB per worker; larger stores, and 0, read every batch from the store",
    )
    device: Literal["auto", "cpu", "cuda"] = "auto"
    tensorboard: bool = Field(default=True, description="also log TensorBoard scalars when a SummaryWriter imports")

    @model_validator(mode="after")
    def _batch_fits_the_workers(self) -> TrainSpec:
        if self.batch_size < self.num_workers:
            raise ValueError(
                f"batch_size = {self.batch_size} must be >= num_workers = {self.num_workers} "
                "(each worker takes a share of every batch)"
            )
        if self.compile is True and self.num_workers > 1:
            raise ValueError(f"compile = true trains one process only, got num_workers = {self.num_workers}")
        return self


def parse_train_spec(data: Any, source: str | None = None) -> TrainSpec:
    """Validate a mapping (from YAML or JSON) into a TrainSpec, or raise TrainSpecError listing every problem."""
    return validate_spec(TrainSpec, data, TrainSpecError, source)
