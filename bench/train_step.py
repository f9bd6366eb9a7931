"""The paper-size training step: where its CPU time goes, and what makes it cheaper.

    taskset -c 1 python bench/train_step.py [--repeats 10] [--variants knobs|compile|trainer] [--json OUT]

The paper's Dubins step at a quarter of its points (batch 16, 100×100 SDF, 1,920 of the
16×16×30 patch points per sample drawn at random each step, the default model, Adam at
lr 1e-4, synthetic targets), on one torch thread; CPU seconds are process time.

1. profile: a step cut into its stages (point draw; the hypernetwork's CNN and latent, its
   head, the main network over the points with d̂ and the loss, each forward and backward;
   the optimizer), median CPU ms over the repeats: the baseline, and the library's float32
   and bf16 steps written in knobs.
2. variants: one knob at a time, then combinations, each with its own model and optimizer,
   stepped in turns so that all see the same load: bf16 autocast of the CNN stages (the
   head, hence Θ, the main network's sines and the loss stay float32), channels-last
   convolutions, numpy's vectorised sine in the main network, the points on the last axis
   of the main network's matmuls, Adam's foreach and fused kernels, a top-k point draw
   instead of a full argsort, and the trainer's step as the library now takes it; with
   --variants compile, `torch.compile` of the main network or of the whole forward beside
   the baseline (compile time reported apart, not in the step); with --variants trainer,
   the baseline and the trainer's step only (float32/bf16, eager/compiled), fewer models
   interleaved, so fewer cache misses between them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))

BATCH, POINTS, RESOLUTION = 16, 1920, 0.06


@dataclass(frozen=True)
class Knobs:
    """One way of taking the step; the defaults are the trainer's step before issue 15."""

    precision: str = "float32"  # of the hypernetwork's CNN stages: float32 or bf16 (autocast)
    channels_last: bool = False
    sine: str = "torch"  # torch.sin or numpy's vectorised sin (custom autograd function)
    points_last: bool = False  # main-network activations (B, width, N) instead of (B, N, width)
    adam: str = "for-loop"  # torch's CPU default; foreach; fused
    draw: str = "argsort"  # first N of a full argsort of random keys, or the N smallest keys by top-k
    compile: str = "none"  # none, main (the main network), model (the whole forward)
    library: bool = False  # the library's forward (`CBFModel` with `training_precision`), as the trainer runs it

    def label(self) -> str:
        if self.library:
            compiled = ", compile model" if self.compile != "none" else ""
            return f"the trainer's step now (precision {self.precision}, adam {self.adam}, draw {self.draw}{compiled})"
        changed = {k: v for k, v in asdict(self).items() if v != getattr(BASELINE, k)}
        return ", ".join(f"{k} {v}" for k, v in changed.items()) or "baseline"


BASELINE = Knobs()


class Problem:
    """The paper-size inputs every variant shares."""

    def __init__(self) -> None:
        from orncbf.dynamics import DubinsCar
        from orncbf.grid import StateGrid, central_patch_slices
        from orncbf.model import MainNetworkSpec
        from orncbf.sdf import signed_distance

        self.grid = StateGrid.for_costmap(DubinsCar(), (100, 100, 30), RESOLUTION)
        rng = np.random.default_rng(0)
        occupancy = rng.uniform(size=(BATCH, 100, 100)) < 0.02
        self.sdf = torch.tensor(np.stack([signed_distance(o, RESOLUTION) for o in occupancy]))  # (B, 100, 100)
        patch = self.grid.states(central_patch_slices(self.grid.shape, (16, 16))).reshape(-1, 3)
        self.patch_states = torch.tensor(patch, dtype=torch.float32)  # (P, 3)
        self.patch_values = torch.randn(BATCH, len(patch), generator=torch.Generator().manual_seed(1)) * 0.3
        self.origin = torch.tensor([-3.0, -3.0])
        self.main_spec = MainNetworkSpec.for_state_grid(self.grid)


# --- the knobs' pieces -----------------------------------------------------------------------


def main_network(features: torch.Tensor, params: dict[str, torch.Tensor], knobs: Knobs) -> torch.Tensor:
    """z (B, N) as `orncbf.model.main_network` computes it, with the knobs' sine and layout."""
    from orncbf.model import sine as numpy_sine

    sine: Callable[[torch.Tensor], torch.Tensor] = numpy_sine if knobs.sine == "numpy" else torch.sin
    depth = len(params) // 2
    if knobs.points_last:
        a = features.transpose(1, 2)  # (B, F, N)
        for k in range(depth):
            a = torch.baddbmm(params[f"layers.{k}.bias"].unsqueeze(2), params[f"layers.{k}.weight"], a)  # (B, out, N)
            a = sine(a) if k < depth - 1 else a
        return a.squeeze(1)
    a = features  # (B, N, F)
    for k in range(depth):
        weight, bias = params[f"layers.{k}.weight"], params[f"layers.{k}.bias"]
        a = torch.baddbmm(bias.unsqueeze(1), a, weight.transpose(1, 2))  # (B, N, out)
        a = sine(a) if k < depth - 1 else a
    return a.squeeze(-1)


class Variant:
    """A model, its optimizer and its step function for one `Knobs`."""

    def __init__(self, problem: Problem, knobs: Knobs) -> None:
        from orncbf.losses import make_loss
        from orncbf.model import CBFModel, ModelConfig

        self.problem, self.knobs = problem, knobs
        torch.manual_seed(0)
        self.model = CBFModel(ModelConfig("orn", problem.main_spec))
        self.model.hypernetwork.training_precision = knobs.precision if knobs.library else "float32"
        if knobs.channels_last:
            self.model.hypernetwork.encoder.to(memory_format=torch.channels_last)
        adam_kind = {"for-loop": {"foreach": False}, "foreach": {"foreach": True}, "fused": {"fused": True}}
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=1e-4, **adam_kind[knobs.adam])
        self.loss = make_loss("rwmse")
        self.generator = torch.Generator().manual_seed(0)
        self.forward: Callable[..., torch.Tensor] = self._forward
        self.main: Callable[..., torch.Tensor] = main_network
        self.compile_seconds = 0.0
        if knobs.compile == "main":
            self.main = torch.compile(main_network, dynamic=False)
        elif knobs.compile == "model":
            self.forward = torch.compile(self._forward, dynamic=False)
        if knobs.compile != "none":
            began = time.perf_counter()
            self.step()  # the first call compiles the forward and its backward
            self.compile_seconds = time.perf_counter() - began

    def draw(self) -> tuple[torch.Tensor, torch.Tensor]:
        """states (B, N, 3) and their targets (B, N), a fresh random subset per sample."""
        problem = self.problem
        keys = torch.rand((BATCH, problem.patch_states.shape[0]), generator=self.generator)
        if self.knobs.draw == "topk":
            index = keys.topk(POINTS, dim=1, largest=False, sorted=False).indices
        else:
            index = keys.argsort(dim=1)[:, :POINTS]
        return problem.patch_states[index], problem.patch_values.gather(1, index)

    def theta(self, sdf: torch.Tensor) -> dict[str, torch.Tensor]:
        hypernetwork = self.model.hypernetwork
        inputs = hypernetwork.inputs(sdf)
        if self.knobs.channels_last:
            inputs = inputs.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.knobs.precision == "bf16"):
            latent = hypernetwork.latent(hypernetwork.encoder(inputs))  # (B, latent_dim)
        return hypernetwork.split(hypernetwork.head(latent.float()))

    def _forward(self, sdf: torch.Tensor, states: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        from orncbf.interpolation_torch import bilinear
        from orncbf.model import featurise

        problem = self.problem
        if self.knobs.library:
            return self.loss(self.model(sdf, states, problem.origin, RESOLUTION), target)
        z = self.main(featurise(states, problem.main_spec), self.theta(sdf), self.knobs)
        h = bilinear(sdf, states[..., :2], problem.origin, RESOLUTION) - F.softplus(z)
        return self.loss(h, target)

    def step(self) -> None:
        states, target = self.draw()
        value = self.forward(self.problem.sdf, states, target)
        self.optimizer.zero_grad(set_to_none=True)
        value.backward()
        self.optimizer.step()


# --- 1. where the baseline's time goes -------------------------------------------------------


def profile(problem: Problem, knobs: Knobs, repeats: int) -> dict[str, float]:
    """Median CPU ms per stage; the graph is cut at the latent and at Θ so that each stage's
    backward is timed on its own."""
    from orncbf.interpolation_torch import bilinear
    from orncbf.model import featurise

    variant = Variant(problem, knobs)
    hypernetwork = variant.model.hypernetwork
    stages: dict[str, list[float]] = {}
    for k in range(repeats + 1):
        marks = [time.process_time()]

        def mark(name: str, marks: list[float] = marks, k: int = k) -> None:
            marks.append(time.process_time())
            if k:  # the first round warms up
                stages.setdefault(name, []).append(1e3 * (marks[-1] - marks[-2]))

        states, target = variant.draw()
        mark("point draw")
        inputs = hypernetwork.inputs(problem.sdf)
        if knobs.channels_last:
            inputs = inputs.contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=knobs.precision == "bf16"):
            latent = hypernetwork.latent(hypernetwork.encoder(inputs)).float()
        mark("CNN + latent forward")
        latent_leaf = latent.detach().requires_grad_()
        theta = hypernetwork.head(latent_leaf)  # (B, P)
        mark("head forward")
        theta_leaf = theta.detach().requires_grad_()
        z = main_network(featurise(states, problem.main_spec), hypernetwork.split(theta_leaf), knobs)
        h = bilinear(problem.sdf, states[..., :2], problem.origin, RESOLUTION) - F.softplus(z)
        value = variant.loss(h, target)
        mark("main network + d̂ + loss forward")
        variant.optimizer.zero_grad(set_to_none=True)
        value.backward()
        mark("main network + d̂ + loss backward")
        theta.backward(theta_leaf.grad)
        mark("head backward")
        latent.backward(latent_leaf.grad)
        mark("CNN + latent backward")
        variant.optimizer.step()
        mark("optimizer")
    medians = {name: float(np.median(ms)) for name, ms in stages.items()}
    return {**medians, "total": sum(medians.values())}


# --- 2. the variants side by side ------------------------------------------------------------


def side_by_side(problem: Problem, variants: list[Knobs], repeats: int) -> dict[str, Any]:
    """CPU and wall s per step of each variant, their steps interleaved."""
    built = {knobs: Variant(problem, knobs) for knobs in variants}
    cpu: dict[Knobs, list[float]] = {knobs: [] for knobs in variants}
    wall: dict[Knobs, list[float]] = {knobs: [] for knobs in variants}
    load_before = os.getloadavg()
    for k in range(repeats + 1):
        for knobs, variant in built.items():
            began, began_cpu = time.perf_counter(), time.process_time()
            variant.step()
            if k:  # the first round warms up
                wall[knobs].append(time.perf_counter() - began)
                cpu[knobs].append(time.process_time() - began_cpu)
    base = float(np.median(cpu[variants[0]]))
    rows = []
    for knobs, variant in built.items():
        median = float(np.median(cpu[knobs]))
        rows.append({
            "label": knobs.label(),
            "knobs": asdict(knobs),
            "cpu_seconds_per_step": median,
            "cpu_seconds_quartiles": [float(q) for q in np.percentile(cpu[knobs], [25, 75])],
            "wall_seconds_per_step": float(np.median(wall[knobs])),
            "cpu_seconds_per_epoch_20000": median * 1250,
            "speedup": base / median,
            "compile_seconds": variant.compile_seconds,
        })  # fmt: skip
    return {"load_before": load_before, "load_after": os.getloadavg(), "steps": repeats, "variants": rows}


# The library's step in knobs: float32 and bf16 (the library also takes channels-last inputs under bf16).
NEUTRAL = Knobs(sine="numpy", points_last=True, adam="fused", draw="topk")
REDUCED = replace(NEUTRAL, precision="bf16", channels_last=True)


def variant_list(which: str) -> list[Knobs]:
    """`knobs`: each knob alone and combined; `compile`: torch.compile beside the baseline and the trainer's
    step; `trainer`: the baseline and the trainer's step in its four settings (precision × compile)."""
    library = [Knobs(library=True, adam="fused", draw="topk", precision=p) for p in ("float32", "bf16")]
    library_compiled = [replace(knobs, compile="model") for knobs in library]
    if which == "trainer":  # few variants: less of the cache thrashing that many interleaved models cause
        return [BASELINE, *library, *library_compiled]
    if which == "compile":
        compiled = [Knobs(compile="main"), Knobs(compile="model")]
        return [BASELINE, *library, *compiled, *library_compiled]
    alone = [
        BASELINE,
        Knobs(precision="bf16"),
        Knobs(channels_last=True),
        Knobs(precision="bf16", channels_last=True),
        Knobs(sine="numpy"),
        Knobs(points_last=True),
        Knobs(adam="foreach"),
        Knobs(adam="fused"),
        Knobs(draw="topk"),
    ]
    return [*alone, NEUTRAL, replace(NEUTRAL, precision="bf16"), REDUCED, *library]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=10, help="timed steps per variant (after one warm-up)")
    parser.add_argument(
        "--variants",
        choices=("knobs", "compile", "trainer"),
        default="knobs",
        help="of 2.; compile takes minutes per compiled variant",
    )
    parser.add_argument("--sections", nargs="+", choices=("profile", "variants"), default=["profile", "variants"])
    parser.add_argument("--json", type=Path, help="write every figure here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    problem = Problem()
    results: dict[str, Any] = {"torch": torch.__version__, "threads": 1, "affinity": sorted(os.sched_getaffinity(0))}
    print(f"torch {torch.__version__}, one thread, CPUs {results['affinity']}, load {os.getloadavg()}")
    if "profile" in args.sections:
        for knobs in (BASELINE, NEUTRAL, REDUCED):
            print(f"\n1. where a step's CPU time goes ({knobs.label()}), median ms over {args.repeats} steps")
            stages = profile(problem, knobs, args.repeats)
            for name, ms in stages.items():
                print(f"   {name:36s} {ms:7.1f}")
            results.setdefault("profile", {})[knobs.label()] = stages
    if "variants" in args.sections:
        print(f"\n2. variants side by side, {args.repeats} interleaved steps each")
        figures = side_by_side(problem, variant_list(args.variants), args.repeats)
        print(f"   load average before {figures['load_before']}, after {figures['load_after']}")
        print(f"   {'variant':60s} {'CPU s':>7s} {'wall s':>7s} {'speed-up':>8s} {'compile s':>9s}")
        for row in figures["variants"]:
            print(
                f"   {row['label']:60s} {row['cpu_seconds_per_step']:7.4f} {row['wall_seconds_per_step']:7.4f} "
                f"{row['speedup']:8.2f} {row['compile_seconds']:9.0f}"
            )
        results["variants"] = figures
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
