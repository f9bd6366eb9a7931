"""The ORN-CBF model (paper sec. IV-B): a CNN hypernetwork that writes a sine MLP.

For an observation o, the hypernetwork reads the discretized SDF d̄ (B, H, W) and
emits every parameter Θ of a small main network; the main network maps a state x
to a scalar z, and

    orn:  h(x|o) = d̂(x|o) − softplus(z)   (paper eq. 16; h < 0 inside observed obstacles)
    on:   h(x|o) = z                        (the ablation without the SDF residual)

with d̂ the bilinear interpolation of d̄ (`orncbf.interpolation_torch`).

Main network. Input φ(x): state dims in order, a periodic dim θ becomes (cos θ, sin θ)
(continuous across the wrap, no seam at ±π), any other dim (x − offset)·scale with
offset/scale mapping the training patch's span onto [−1, 1] (px, py over the 16×16
positional patch, velocities over their bounds), the input range SIREN's init assumes.
Hidden layers a ← sin(W a + b) with SIREN's ω0 folded into W and b; the last layer is
linear to one output. Parameters are named as in `nn.Linear` stacks
("layers.0.weight" (out, in), "layers.0.bias" (out,), ...).

Hypernetwork. A CNN over two channels, tanh(d̄/σ) (near-obstacle detail kept, the far
field bounded) and the occupancy mask d̄ < 0 (exactly the observed failure set under
`orncbf.sdf`'s convention: every free cell is ≥ 0.14 r); stride-2 stages (He init,
zero biases, so Θ depends on the observation from the start); an adaptive
average pool to a fixed k×k map, so 12×12, 80×80 and 100×100 observations share
one model and the latent keeps where things are relative to the robot (a global pool
would not); a LayerNorm'd latent; one linear head whose outputs are exactly Θ.

Precision. While training, the CNN stages and the latent layer may compute in bfloat16
(`HyperNetwork.training_precision`, set by the trainer: on CPUs with native BF16 it takes
~40 % off their forward and backward, docs/benchmarks.md). The head, hence Θ, the main
network's sines (sin(ω0·…) is precision sensitive) and the loss stay in the parameters'
dtype, and evaluation (eval mode: validation, calibration, payloads) always runs in full
precision, the model a robot runs.

Initialisation (Chang et al., "Principled Weight Initialization for Hypernetworks",
ICLR 2020, hyperfan-in). The LayerNorm makes every latent e satisfy mean(e²) = 1 for any
input, so head rows drawn with variance Var_target / latent_dim emit main-network
parameters of variance Var_target. Targets are SIREN's (Sitzmann et al. 2020), ω0
folded: first layer U(±ω0/in), hidden U(±√(6/in)), last (linear) U(±√(6/in)/ω0);
biases `BIAS_TO_WEIGHT_STD` times their layer's weight std. The head bias starts at 0.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from orncbf.grid import StateGrid, central_patch_slices
from orncbf.interpolation_torch import bilinear
from orncbf.runtime import payload_format

# Emitted biases are small next to the weights (a small phase shift per unit): their
# std is this fraction of the layer's SIREN weight std.
BIAS_TO_WEIGHT_STD = 0.1

Variant = Literal["orn", "on"]
VARIANTS: tuple[str, ...] = ("orn", "on")
Precision = Literal["float32", "bf16"]
PRECISIONS: tuple[str, ...] = ("float32", "bf16")


class ModelConfigError(ValueError):
    """Model arguments that do not describe a buildable model."""


# --- configuration -------------------------------------------------------------------


@dataclass(frozen=True)
class MainNetworkSpec:
    """The main network: its input featurisation φ(x) and layer widths."""

    state_dim: int
    periodic: tuple[bool, ...]  # per state dim; periodic dims ignore offset/scale
    offset: tuple[float, ...]  # per state dim, subtracted before scaling
    scale: tuple[float, ...]  # per state dim, > 0
    hidden: tuple[int, ...] = (32, 32, 32, 16, 16, 16, 8, 8, 8)
    # SIREN's first-layer frequency, folded into the emitted weights. SIREN's 30 suits dense
    # images; over a 8–16-node patch it stalls training (loss plateau, docs/benchmarks.md), 10 does not.
    omega_0: float = 10.0

    def __post_init__(self) -> None:
        n = self.state_dim
        if not (isinstance(n, int) and n >= 2):
            raise ModelConfigError(f"main.state_dim must be an int >= 2 (px, py first), got {n!r}")
        for name in ("periodic", "offset", "scale"):
            if len(getattr(self, name)) != n:
                raise ModelConfigError(
                    f"main.{name} must have state_dim = {n} entries, got {list(getattr(self, name))}"
                )
        if any(self.periodic[:2]):
            raise ModelConfigError(f"main.periodic must be False for px, py, got {list(self.periodic)}")
        if not all(math.isfinite(s) and s > 0 for s in self.scale):
            raise ModelConfigError(f"main.scale must be finite and > 0, got {list(self.scale)}")
        if not self.hidden or not all(isinstance(k, int) and k > 0 for k in self.hidden):
            raise ModelConfigError(f"main.hidden must be a non-empty list of positive ints, got {self.hidden!r}")
        if not self.omega_0 > 0:
            raise ModelConfigError(f"main.omega_0 must be > 0, got {self.omega_0!r}")

    @classmethod
    def from_spans(cls, lower: Any, upper: Any, periodic: Any, **architecture: Any) -> MainNetworkSpec:
        """Map each non-periodic dim's span [lower, upper] onto [−1, 1]."""
        lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        periodic = tuple(bool(p) for p in periodic)
        if lower.shape != upper.shape or lower.shape != (len(periodic),):
            raise ModelConfigError(
                f"lower {lower.tolist()}, upper {upper.tolist()} and periodic {list(periodic)} "
                "must have one entry per state dim"
            )
        width = np.where(periodic, 2.0, upper - lower)
        if not np.all(width > 0):
            raise ModelConfigError(
                f"each non-periodic span needs lower < upper, got lower {lower.tolist()}, upper {upper.tolist()}"
            )
        offset = np.where(periodic, 0.0, (lower + upper) / 2)
        return cls(len(periodic), periodic, tuple(offset.tolist()), tuple((2.0 / width).tolist()), **architecture)

    @classmethod
    def for_state_grid(cls, grid: StateGrid, patch: tuple[int, int] = (16, 16), **architecture: Any) -> MainNetworkSpec:
        """Featurisation for training on the central `patch` of `grid` (outermost nodes ↦ ±1)."""
        slices = central_patch_slices(grid.shape, patch)
        nodes = [c[s] for c, s in zip(grid.coordinates, slices, strict=True)]
        periodic = [d in grid.periodic_dims for d in range(grid.ndim)]
        return cls.from_spans([c[0] for c in nodes], [c[-1] for c in nodes], periodic, **architecture)

    @property
    def feature_dim(self) -> int:
        return self.state_dim + sum(self.periodic)

    @property
    def layer_sizes(self) -> list[tuple[int, int]]:
        """(in, out) of every linear layer, the last one to the single output."""
        widths = [self.feature_dim, *self.hidden, 1]
        return list(itertools.pairwise(widths))

    def parameter_shapes(self) -> dict[str, tuple[int, ...]]:
        """Named shapes of Θ in emission order, `nn.Linear` layout."""
        shapes: dict[str, tuple[int, ...]] = {}
        for k, (fan_in, fan_out) in enumerate(self.layer_sizes):
            shapes[f"layers.{k}.weight"] = (fan_out, fan_in)
            shapes[f"layers.{k}.bias"] = (fan_out,)
        return shapes

    def target_variance(self, name: str) -> float:
        """SIREN's variance for parameter `name`, ω0 folded (module docstring)."""
        _, index, kind = name.split(".")
        k = int(index)
        fan_in = self.layer_sizes[k][0]
        if k == 0:
            weight = (self.omega_0 / fan_in) ** 2 / 3  # U(±ω0/in)
        elif k == len(self.layer_sizes) - 1:
            weight = 2.0 / (fan_in * self.omega_0**2)  # U(±√(6/in)/ω0), no sine after it
        else:
            weight = 2.0 / fan_in  # U(±√(6/in))
        return weight if kind == "weight" else BIAS_TO_WEIGHT_STD**2 * weight


@dataclass(frozen=True)
class HyperNetworkConfig:
    """The CNN over the SDF and its head."""

    channels: tuple[int, ...] = (16, 32, 64, 128)  # one stride-2 stage each
    pooled_size: int = 4  # the last stage is average-pooled to pooled_size²  cells
    latent_dim: int = 256
    sdf_scale: float = 1.0  # σ in tanh(d̄/σ), metres
    occupancy_channel: bool = True  # add the mask d̄ < 0 as a second input channel

    def __post_init__(self) -> None:
        if not self.channels or not all(isinstance(c, int) and c > 0 for c in self.channels):
            raise ModelConfigError(f"hyper.channels must be a non-empty list of positive ints, got {self.channels!r}")
        for name in ("pooled_size", "latent_dim"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ModelConfigError(f"hyper.{name} must be a positive int, got {value!r}")
        if not self.sdf_scale > 0:
            raise ModelConfigError(f"hyper.sdf_scale must be > 0 m, got {self.sdf_scale!r}")

    @property
    def in_channels(self) -> int:
        return 1 + int(self.occupancy_channel)


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a `CBFModel`; a checkpoint carries `to_dict()`."""

    variant: Variant
    main: MainNetworkSpec
    hyper: HyperNetworkConfig = field(default_factory=HyperNetworkConfig)

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ModelConfigError(f"variant must be one of {list(VARIANTS)}, got {self.variant!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (tuples become lists)."""
        return {"variant": self.variant, "main": _jsonable(asdict(self.main)), "hyper": _jsonable(asdict(self.hyper))}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        _check_keys(data, {"variant", "main", "hyper"}, "model")
        for required in ("variant", "main"):
            if required not in data:
                raise ModelConfigError(f"model.{required} is missing (accepted keys: variant, main, hyper)")
        return cls(
            variant=data["variant"],
            main=_dataclass_from_dict(MainNetworkSpec, data["main"], "main"),
            hyper=_dataclass_from_dict(HyperNetworkConfig, data.get("hyper", {}), "hyper"),
        )


def _jsonable(values: dict[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


def _check_keys(data: Any, allowed: set[str], label: str) -> None:
    if not isinstance(data, dict):
        raise ModelConfigError(f"{label} must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ModelConfigError(f"{label} has unknown keys {unknown}; accepted: {sorted(allowed)}")


def _dataclass_from_dict(cls: Any, data: dict[str, Any], label: str) -> Any:
    _check_keys(data, {f.name for f in fields(cls)}, label)
    try:
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})
    except TypeError as error:
        raise ModelConfigError(f"{label}: {error}") from None


# --- main network --------------------------------------------------------------------


def featurise(states: torch.Tensor, spec: MainNetworkSpec) -> torch.Tensor:
    """φ(x): states (..., n) -> features (..., spec.feature_dim)."""
    columns = []
    for d in range(spec.state_dim):
        x = states[..., d]
        if spec.periodic[d]:
            columns += [torch.cos(x), torch.sin(x)]
        else:
            columns.append((x - spec.offset[d]) * spec.scale[d])
    return torch.stack(columns, dim=-1)


class _NumpySine(torch.autograd.Function):
    """sin(x) through numpy's vectorised kernels, cos(x) kept for the backward.

    torch's CPU sin is not vectorised here (2.4 ms for 16×1,920×32 floats on one thread,
    numpy 0.9 ms, docs/benchmarks.md), and the sines were a sixth of a paper-size step.
    """

    @staticmethod
    def forward(ctx: Any, x: torch.Tensor) -> torch.Tensor:
        values = x.detach().numpy()
        if ctx.needs_input_grad[0]:
            ctx.save_for_backward(torch.from_numpy(np.cos(values)))
        return torch.from_numpy(np.sin(values))

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad: torch.Tensor) -> torch.Tensor:
        (cosine,) = ctx.saved_tensors
        return grad * cosine


def sine(x: torch.Tensor) -> torch.Tensor:
    """sin(x), numpy's kernels for CPU float32/float64 tensors (once differentiable), torch.sin otherwise
    and under `torch.compile` (whose generated CPU code vectorises sin itself)."""
    if x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and not torch.compiler.is_compiling():
        return _NumpySine.apply(x)
    return torch.sin(x)


def main_network(features: torch.Tensor, params: dict[str, torch.Tensor]) -> torch.Tensor:
    """z for a batch of observations, each with its own Θ.

    features (B, N, F); params {"layers.k.weight": (B, out, in), "layers.k.bias": (B, out)};
    returns (B, N). One batched matmul per layer, no loop over the batch, the points on the
    activations' last axis (W·a rather than a·Wᵀ: a few % less CPU per paper-size step).
    """
    depth = len(params) // 2
    a = features.transpose(1, 2)  # (B, F, N)
    for k in range(depth):
        weight = params[f"layers.{k}.weight"]  # (B, out, in)
        bias = params[f"layers.{k}.bias"]  # (B, out)
        a = torch.baddbmm(bias.unsqueeze(2), weight, a)  # (B, out, N)
        if k < depth - 1:
            a = sine(a)
    return a.squeeze(1)  # (B, N)


# --- hypernetwork --------------------------------------------------------------------


class HyperNetwork(nn.Module):
    """d̄ (B, H, W) -> Θ, a dict of (B, *shape) tensors named as `MainNetworkSpec.parameter_shapes`."""

    def __init__(self, config: HyperNetworkConfig, main: MainNetworkSpec) -> None:
        super().__init__()
        self.config = config
        # The CNN's and latent layer's compute precision in training mode (module docstring); a
        # setting of the run, not of the model: not saved, float32 after loading.
        self.training_precision: Precision = "float32"
        self.shapes = main.parameter_shapes()
        stages: list[nn.Module] = []
        c_in = config.in_channels
        for c_out in config.channels:  # each stage halves H and W
            stages += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU()]
            stages += [nn.Conv2d(c_out, c_out, 3, padding=1), nn.ReLU()]
            c_in = c_out
        self.encoder = nn.Sequential(*stages, nn.AdaptiveAvgPool2d(config.pooled_size), nn.Flatten())
        self.latent = nn.Sequential(
            nn.Linear(c_in * config.pooled_size**2, config.latent_dim), nn.ReLU(), nn.LayerNorm(config.latent_dim)
        )
        self.head = nn.Linear(config.latent_dim, sum(math.prod(s) for s in self.shapes.values()))
        self._init_encoder()
        self._init_head(main)

    def _init_encoder(self) -> None:
        """He init, zero biases: the latent must depend on the observation from the start.

        With PyTorch's default init the signal shrinks layer by layer until the biases
        dominate, and every observation gets almost the same Θ (measured on random
        100×100 costmaps: the latent's std across observations is ~1e-3 of its total
        std; with this init ~0.17, and ReLU keeps it for small SDF inputs, where GELU ≈ x/2
        would halve the signal per layer).
        """
        for module in [*self.encoder, self.latent[0]]:
            if isinstance(module, nn.Conv2d | nn.Linear):
                nn.init.kaiming_normal_(module.weight, nonlinearity="relu")
                assert module.bias is not None
                nn.init.zeros_(module.bias)

    def _init_head(self, main: MainNetworkSpec) -> None:
        """Hyperfan-in: mean(e²) = 1 after the LayerNorm, so row variance target/latent_dim."""
        with torch.no_grad():
            self.head.bias.zero_()
            row = 0
            for name, shape in self.shapes.items():
                rows = math.prod(shape)
                std = math.sqrt(main.target_variance(name) / self.config.latent_dim)
                self.head.weight[row : row + rows].normal_(0.0, std)
                row += rows

    def inputs(self, sdf: torch.Tensor) -> torch.Tensor:
        """The CNN's input channels (B, C, H, W) from d̄ (B, H, W) in metres."""
        channels = [torch.tanh(sdf / self.config.sdf_scale)]
        if self.config.occupancy_channel:
            channels.append((sdf < 0).to(sdf.dtype))
        return torch.stack(channels, dim=1)

    def forward(self, sdf: torch.Tensor) -> dict[str, torch.Tensor]:
        inputs = self.inputs(sdf)  # (B, C, H, W)
        reduced = self.training and self.training_precision == "bf16"
        if reduced:  # oneDNN's bf16 convolutions are faster on channels-last (NHWC) activations
            inputs = inputs.contiguous(memory_format=torch.channels_last)
        with torch.autocast(sdf.device.type, dtype=torch.bfloat16, enabled=reduced):
            e = self.latent(self.encoder(inputs))  # (B, latent_dim)
        return self.split(self.head(e.to(self.head.weight.dtype)))

    def split(self, theta: torch.Tensor) -> dict[str, torch.Tensor]:
        """The head's output (B, P) as named parameter tensors (B, *shape)."""
        sizes = [math.prod(s) for s in self.shapes.values()]
        return {
            name: chunk.reshape(-1, *shape)
            for (name, shape), chunk in zip(self.shapes.items(), theta.split(sizes, dim=1), strict=True)
        }


# --- the CBF -------------------------------------------------------------------------


class CBFModel(nn.Module):
    """h(x|o) for a batch of observations (orn or on variant)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.hypernetwork = HyperNetwork(config.hyper, config.main)

    def emit(self, sdf: torch.Tensor) -> dict[str, torch.Tensor]:
        """Θ for each observation: sdf (B, H, W) -> {name: (B, *shape)}."""
        return self.hypernetwork(sdf)

    def forward(self, sdf: torch.Tensor, states: torch.Tensor, origin: torch.Tensor, resolution: float) -> torch.Tensor:
        """sdf (B, H, W) metres, states (B, N, n), origin (B, 2) or (2,) -> h (B, N)."""
        return self.evaluate(self.emit(sdf), sdf, states, origin, resolution)

    def evaluate(
        self,
        params: dict[str, torch.Tensor],
        sdf: torch.Tensor,
        states: torch.Tensor,
        origin: torch.Tensor,
        resolution: float,
    ) -> torch.Tensor:
        """h (B, N) with already emitted Θ (the hypernetwork runs once per observation)."""
        z = main_network(featurise(states, self.config.main), params)  # (B, N)
        if self.config.variant == "on":
            return z
        return bilinear(sdf, states[..., :2], origin, resolution) - F.softplus(z)  # paper eq. 16

    @torch.no_grad()
    def to_payload(
        self, sdf_one: Any, origin: Any, resolution: float, state_names: Any, margin: float = 0.0
    ) -> dict[str, Any]:
        """The JSON-able main network for one observation d̄ (H, W), as the runtime consumes it;
        the runtime returns h − `margin` (the checkpoint's calibrated δ ≥ 0, `orncbf.checkpoints.margin`)."""
        spec = self.config.main
        if not 0 <= margin < math.inf:
            raise ModelConfigError(f"margin = {margin!r} must be a finite number >= 0 (metres subtracted from h)")
        state_names = [str(s) for s in state_names]
        if len(state_names) != spec.state_dim:
            raise ModelConfigError(f"state_names {state_names} must have main.state_dim = {spec.state_dim} entries")
        parameter = next(self.parameters())
        sdf = torch.as_tensor(sdf_one, dtype=parameter.dtype, device=parameter.device)
        if sdf.ndim != 2:
            raise ModelConfigError(f"sdf_one must be one (H, W) grid, got shape {tuple(sdf.shape)}")
        params = self.emit(sdf[None])
        layers = [
            {"weight": params[f"layers.{k}.weight"][0].tolist(), "bias": params[f"layers.{k}.bias"][0].tolist()}
            for k in range(len(spec.layer_sizes))
        ]
        return {
            "format": payload_format.FORMAT,
            "variant": self.config.variant,
            "state_names": state_names,
            "input": {"offset": list(spec.offset), "scale": list(spec.scale), "periodic": list(spec.periodic)},
            "layers": layers,
            "activation": payload_format.ACTIVATION,
            "output": payload_format.OUTPUT_OF_VARIANT[self.config.variant],
            "sdf": {
                "values": sdf.tolist(),
                "resolution": float(resolution),
                "origin": [float(v) for v in torch.as_tensor(origin, dtype=torch.float64).reshape(2).tolist()],
            },
            "margin": float(margin),
        }
