"""Training throughput and what makes an epoch faster without hurting validation.

    python bench/train_throughput.py [--store URI] [--epochs K] [--json OUT]

1. epoch: one epoch on a fixed store, the library's batched main network against a
   straightforward implementation that runs the main network sample by sample with
   `torch.func.functional_call` (hypernetwork batched in both); samples/s, s/epoch and
   peak RSS, each variant in its own process so that the peaks are its own.
2. paper step: one optimizer step of the paper's Dubins setting (batch 16, 100×100 SDF,
   16×16×30 points, the 4-stage CNN) on synthetic targets, both ways, and the epoch time
   it implies for 20,000 samples (1,250 steps) against the paper's ~18 s on an RTX 3090.
3. speed-ups: K epochs each of the baseline (float32), a random quarter of the patch points per
   step, a leaner hypernetwork head (latent 64 instead of 256), bf16 autocast of the
   hypernetwork's CNN (`precision: bf16`) and `torch.compile` of the training forward
   (`compile: true`), each alone and with a quarter of the points; s/epoch and validation
   metrics after the same epochs (--candidates picks which).
5. paper points: the paper's step with every one of the 7,680 points against a random
   half (3,840) and quarter (1,920) (`points_per_sample`, as in 3.), side by side in one
   process, steps interleaved so that all see the same load; CPU and wall seconds per step.
4. featurisation: K epochs with θ ↦ (cos θ, sin θ) and inputs scaled to [−1, 1] against raw
   states.

The fixed store: the datagen tiny Dubins preset (specs/dubins_tiny.yaml) with 48 source
costmaps (×8 = 384 samples of 8×8×18 points), generated once in-process into --cache.
Short runs use the paper's lr 1e-4: at 1e-3 Adam moves every emitted parameter by about
lr·‖latent‖₁ ≈ 0.2 per step and the main network collapses to a nearly constant output.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.func import functional_call

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))  # the tests' plain main network, the loop this benchmark times against
METRICS = ("val_loss", "val_rmse", "val_near_zero_rmse", "val_iou", "val_false_safe_rate", "val_false_unsafe_rate")


def bench_store(cache: Path, costmaps: int) -> str:
    """The fixed store (generated once through the datagen pipeline's in-process loop)."""
    from orncbf.store import DatasetReader, StoreError

    uri = cache / f"dubins_tiny_{costmaps}"
    try:
        if len(DatasetReader(str(uri))) == costmaps * 8:
            return str(uri)
    except StoreError:
        pass
    from pipelines.datagen.job import run_job
    from schemas.datagen import JobSpec
    from schemas.spec_file import read_spec_file

    data = read_spec_file(REPO / "specs" / "dubins_tiny.yaml")
    data["name"] = f"dubins_tiny_{costmaps}"
    data["costmaps"]["count"] = costmaps
    began = time.perf_counter()
    report = run_job(JobSpec.model_validate(data), str(uri), in_process=True, progress=False)
    print(f"generated {uri}: {report.status['samples_done']} samples in {time.perf_counter() - began:.0f} s")
    return str(uri)


def base_spec(**overrides: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "name": "bench",
        "epochs": 1,
        "batch_size": 16,
        "val_fraction": 0.25,
        "optimizer": {"lr": 1e-4},
        "device": "cpu",
        "precision": "float32",  # the candidates below say where they change it
        "tensorboard": False,
    }
    spec.update(overrides)
    return spec


# --- 1. one epoch, batched vs a functional_call loop ------------------------------------------


def loop_forward(model: Any, main: Any, sdf: torch.Tensor, states: torch.Tensor, origin: torch.Tensor, r: float):
    """h (B, N) with the main network run per sample through functional_call (the straightforward way)."""
    from orncbf.interpolation_torch import bilinear
    from orncbf.model import featurise

    params = model.emit(sdf)  # the hypernetwork is batched in both implementations
    spec = model.config.main
    rows = []
    for i in range(sdf.shape[0]):
        own = {name: tensor[i] for name, tensor in params.items()}
        z = functional_call(main, own, (featurise(states[i], spec),))  # (N,)
        if model.config.variant == "on":
            rows.append(z)
        else:
            rows.append(bilinear(sdf[i : i + 1], states[i : i + 1, :, :2], origin, r)[0] - F.softplus(z))
    return torch.stack(rows)


def run_epoch_variant(variant: str, store: str, epochs: int) -> dict[str, Any]:
    """Train `epochs` epochs with `variant` ('batched' or 'loop'); time the last one."""
    from orncbf.losses import make_loss
    from orncbf.model import CBFModel
    from orncbf.store import DatasetReader
    from orncbf.training import model_config
    from orncbf.training.batches import BatchSource, prefetch, split_positions
    from orncbf.training.geometry import DatasetGeometry
    from schemas.train import parse_train_spec
    from tests.orncbf.reference_main_network import PlainMainNetwork

    torch.set_num_threads(1)
    spec = parse_train_spec(base_spec())
    reader = DatasetReader(store)
    geometry = DatasetGeometry.from_reader(reader)
    train, _ = split_positions(reader, spec.val_fraction, spec.seed)
    torch.manual_seed(0)
    model = CBFModel(model_config(spec, geometry))
    main = PlainMainNetwork(model.config.main)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss = make_loss("rwmse")
    source = BatchSource(reader, geometry)
    origin = torch.tensor(geometry.origin)
    seconds = []
    for epoch in range(epochs):
        steps = source.training_epoch(train, spec.batch_size, spec.seed, epoch)
        resting = reset_peak_rss()
        began = time.perf_counter()
        for batch in prefetch(source.load_training(s) for s in steps):
            if variant == "batched":
                h = model(batch.sdf, batch.states, origin, geometry.resolution)
            else:
                h = loop_forward(model, main, batch.sdf, batch.states, origin, geometry.resolution)
            value = loss(h, batch.value)
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
        seconds.append(time.perf_counter() - began)
    samples = sum(len(s.positions) for s in steps)
    return {
        "variant": variant,
        "seconds_per_epoch": seconds[-1],
        "samples_per_second": samples / seconds[-1],
        "samples_per_epoch": samples,
        "points_per_sample": source.patch_points,
        "peak_rss_mib": peak_rss_mib(),
        "epoch_rss_growth_mib": peak_rss_mib() - resting,
    }


def reset_peak_rss() -> float:
    """Reset the kernel's RSS high-water mark (Linux clear_refs 5); returns the current RSS (MiB)."""
    Path("/proc/self/clear_refs").write_text("5")
    return _status_mib("VmRSS")


def peak_rss_mib() -> float:
    """RSS high-water mark since `reset_peak_rss` (MiB); the process's ru_maxrss where /proc lacks it."""
    try:
        return _status_mib("VmHWM")
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _status_mib(key: str) -> float:
    line = next(x for x in Path("/proc/self/status").read_text().splitlines() if x.startswith(key + ":"))
    return int(line.split()[1]) / 1024


def in_subprocess(function: str, *arguments: str) -> dict[str, Any]:
    command = [sys.executable, __file__, "--internal", function, *arguments]
    finished = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=True)
    return json.loads(finished.stdout.strip().splitlines()[-1])


# --- 2. the paper's step, synthetic -----------------------------------------------------------


def paper_step(repeats: int = 3) -> dict[str, Any]:
    """s per optimizer step at the paper's Dubins sizes, batched vs functional_call loop."""
    from orncbf.dynamics import DubinsCar
    from orncbf.grid import StateGrid, central_patch_slices
    from orncbf.losses import make_loss
    from orncbf.model import CBFModel, MainNetworkSpec, ModelConfig
    from orncbf.sdf import signed_distance
    from tests.orncbf.reference_main_network import PlainMainNetwork

    torch.set_num_threads(1)
    grid = StateGrid.for_costmap(DubinsCar(), (100, 100, 30), 0.06)
    rng = np.random.default_rng(0)
    occupancy = rng.uniform(size=(16, 100, 100)) < 0.02
    sdf = torch.tensor(np.stack([signed_distance(o, 0.06) for o in occupancy]))
    patch_states = grid.states(central_patch_slices(grid.shape, (16, 16))).reshape(1, -1, 3)
    states = torch.tensor(patch_states, dtype=torch.float32).expand(16, -1, -1)
    origin = torch.tensor([-3.0, -3.0])
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", MainNetworkSpec.for_state_grid(grid)))
    main = PlainMainNetwork(model.config.main)
    target = torch.randn(16, states.shape[1]) * 0.3
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    loss = make_loss("rwmse")
    timings: dict[str, Any] = {"points_per_sample": states.shape[1], "batch": 16}
    for variant in ("batched", "loop", "hypernetwork_only"):
        spent = []
        for k in range(repeats + 1):
            began = time.perf_counter()
            if variant == "batched":
                h = model(sdf, states, origin, 0.06)
            elif variant == "loop":
                h = loop_forward(model, main, sdf, states, origin, 0.06)
            else:
                h = torch.cat([p.reshape(16, -1) for p in model.emit(sdf).values()], dim=1)
            value = loss(h, target) if variant != "hypernetwork_only" else h.square().mean()
            optimizer.zero_grad()
            value.backward()
            optimizer.step()
            if k:  # the first step warms up
                spent.append(time.perf_counter() - began)
        timings[f"{variant}_seconds_per_step"] = float(np.median(spent))
    timings["epoch_seconds_20000_samples"] = timings["batched_seconds_per_step"] * 1250
    return timings


# --- 3 and 4. short runs through the library's fit --------------------------------------------


def paper_points(
    repeats: int, points: tuple[int, ...] = (7680, 3840, 1920), threads: tuple[int, ...] = (1,)
) -> dict[str, Any]:
    """CPU and wall s per paper-size optimizer step for each points-per-sample, interleaved in one process.

    The subset is drawn per step and sample as `BatchSource.load_training` draws it (a random
    permutation's first N), so the draw is part of the timed step.
    """
    from orncbf.dynamics import DubinsCar
    from orncbf.grid import StateGrid, central_patch_slices
    from orncbf.losses import make_loss
    from orncbf.model import CBFModel, MainNetworkSpec, ModelConfig
    from orncbf.sdf import signed_distance

    torch.set_num_threads(1)
    grid = StateGrid.for_costmap(DubinsCar(), (100, 100, 30), 0.06)
    rng = np.random.default_rng(0)
    occupancy = rng.uniform(size=(16, 100, 100)) < 0.02
    sdf = torch.tensor(np.stack([signed_distance(o, 0.06) for o in occupancy]))
    patch_states = torch.tensor(grid.states(central_patch_slices(grid.shape, (16, 16))).reshape(-1, 3))
    patch_states = patch_states.to(torch.float32)
    patch_values = torch.randn(16, patch_states.shape[0]) * 0.3  # synthetic targets, one per patch point
    origin = torch.tensor([-3.0, -3.0])
    loss = make_loss("rwmse")
    generator = torch.Generator().manual_seed(0)

    def make_step(count: int) -> Any:
        torch.manual_seed(0)
        model = CBFModel(ModelConfig("orn", MainNetworkSpec.for_state_grid(grid)))
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)

        def step() -> None:
            if count >= patch_states.shape[0]:
                states, target = patch_states.expand(16, -1, -1), patch_values
            else:
                index = torch.rand((16, patch_states.shape[0]), generator=generator).argsort(dim=1)[:, :count]
                states, target = patch_states[index], patch_values.gather(1, index)
            value = loss(model(sdf, states, origin, 0.06), target)
            optimizer.zero_grad(set_to_none=True)
            value.backward()
            optimizer.step()

        return step

    variants = [(count, t) for t in threads for count in points]
    steps = {variant: make_step(variant[0]) for variant in variants}
    cpu: dict[tuple[int, int], list[float]] = {variant: [] for variant in variants}
    wall: dict[tuple[int, int], list[float]] = {variant: [] for variant in variants}
    load_before = os.getloadavg()
    for k in range(repeats + 1):
        for (count, thread_count), step in steps.items():
            torch.set_num_threads(thread_count)
            began, began_cpu = time.perf_counter(), time.process_time()
            step()
            if k:  # the first round warms up
                wall[count, thread_count].append(time.perf_counter() - began)
                cpu[count, thread_count].append(time.process_time() - began_cpu)
    torch.set_num_threads(1)
    figures: dict[str, Any] = {"load_before": load_before, "load_after": os.getloadavg(), "steps": repeats}
    base = float(np.median(cpu[points[0], threads[0]]))
    for count, thread_count in variants:
        name = f"points_{count}" + (f"_threads_{thread_count}" if len(threads) > 1 else "")
        figures[name] = {
            "cpu_seconds_per_step": float(np.median(cpu[count, thread_count])),
            "wall_seconds_per_step": float(np.median(wall[count, thread_count])),
            "cpu_seconds_per_epoch_20000": float(np.median(cpu[count, thread_count])) * 1250,
            "wall_seconds_per_epoch_20000": float(np.median(wall[count, thread_count])) * 1250,
            "cpu_speedup": base / float(np.median(cpu[count, thread_count])),
        }
    return figures


def short_run(store: str, epochs: int, label: str, overrides: dict[str, Any]) -> dict:
    from orncbf.store import DatasetReader
    from orncbf.training import fit
    from schemas.train import parse_train_spec

    torch.set_num_threads(1)
    spec = parse_train_spec(base_spec(epochs=epochs, **overrides))
    with tempfile.TemporaryDirectory() as out:
        began = time.perf_counter()
        records = fit(spec, DatasetReader(store), out, progress=False).records
        total = time.perf_counter() - began
        between = between_heading_nodes(Path(out) / "last", store, spec.val_fraction, spec.seed)
    last = records[-1]
    return {
        **between,
        "label": label,
        "epochs": epochs,
        "seconds_per_epoch_median": float(np.median([r["seconds"] for r in records])),
        "seconds_total": total,
        **{name: last[name] for name in METRICS},
        "val_occupied_nonnegative": last["val_occupied_nonnegative"],
    }


@torch.no_grad()
def between_heading_nodes(checkpoint: Path, store: str, val_fraction: float, seed: int) -> dict[str, float]:
    """RMSE of h against V halfway between the heading nodes, on the validation samples.

    Training and the epoch metrics see the θ nodes only; a robot's heading falls anywhere,
    including (π − Δθ, π), past the last node, where raw θ is an extrapolation and (cos θ, sin θ)
    is the same as near −π. V there is the periodic linear interpolation of the neighbouring
    nodes (an O(Δθ²) error, the same for both featurisations).
    """
    from orncbf.checkpoints.load import load_checkpoint
    from orncbf.store import DatasetReader
    from orncbf.training.batches import split_positions
    from orncbf.training.geometry import DatasetGeometry

    reader = DatasetReader(store)
    geometry = DatasetGeometry.from_reader(reader)
    if not geometry.dynamics.periodic_dims:
        return {}
    axis = geometry.dynamics.periodic_dims[0]
    model = load_checkpoint(checkpoint).model
    nodes = np.asarray(geometry.patch_coordinates[axis])
    coordinates = [np.asarray(c) for c in geometry.patch_coordinates]
    coordinates[axis] = nodes + (nodes[1] - nodes[0]) / 2
    states = np.stack(np.meshgrid(*coordinates, indexing="ij"), axis=-1).reshape(1, -1, len(coordinates))
    _, validation = split_positions(reader, val_fraction, seed)
    squared, wrap_squared = [], []
    origin = torch.tensor(geometry.origin)
    for start in range(0, len(validation), 16):
        batch = reader.read(np.sort(validation)[start : start + 16], fields=("sdf", "value"))
        value = batch["value"]
        halfway = 0.5 * (value + np.roll(value, -1, axis=1 + axis))  # (B, *patch), V between node k and k+1
        b = len(value)
        h = model(torch.from_numpy(batch["sdf"]), torch.tensor(states, dtype=torch.float32).expand(b, -1, -1), origin,
                  geometry.resolution).numpy().reshape(halfway.shape)  # fmt: skip
        error = (h - halfway) ** 2
        squared.append(error.reshape(b, -1))
        wrap_squared.append(np.take(error, -1, axis=1 + axis).reshape(b, -1))  # halfway from the last node to π
    return {
        "rmse_between_heading_nodes": float(np.sqrt(np.concatenate(squared).mean())),
        "rmse_past_last_heading_node": float(np.sqrt(np.concatenate(wrap_squared).mean())),
    }


def print_table(rows: list[dict[str, Any]], columns: list[str]) -> None:
    print("  ".join(f"{c:>22}" for c in columns))
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c)
            cells.append(f"{value:>22.4g}" if isinstance(value, float) and math.isfinite(value) else f"{value!s:>22}")
        print("  ".join(cells))


def mean_over_seeds(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The seed-average of short runs with one label (numbers averaged, None where any is None)."""
    averaged: dict[str, Any] = {"label": rows[0]["label"], "seeds": len(rows)}
    for key in rows[0]:
        values = [r[key] for r in rows]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values) and key != "seed":
            averaged[key] = float(np.mean(values))
    return averaged


def short_runs(store: str, epochs: int, label: str, overrides: dict[str, Any], seeds: list[int]) -> dict:
    rows = [{**short_run(store, epochs, label, {**overrides, "seed": seed}), "seed": seed} for seed in seeds]
    return {**mean_over_seeds(rows), "per_seed": rows}


SECTIONS = ("epoch", "paper", "speedups", "features", "paper-points")
CANDIDATES = ("baseline", "points", "half", "lean", "bf16", "points-bf16", "compile", "points-compile")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", help="a dataset store (default: the fixed bench store in --cache)")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "orncbf-bench")
    parser.add_argument("--costmaps", type=int, default=48, help="source costmaps of the fixed store")
    parser.add_argument("--epochs", type=int, default=12, help="epochs of each short run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of each short run (averaged)")
    parser.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument("--variants", nargs="+", choices=("orn", "on"), default=["orn"], help="for the featurisation")
    parser.add_argument(
        "--candidates", nargs="+", choices=CANDIDATES, default=["baseline", "points", "lean"], help="of 3."
    )
    parser.add_argument("--repeats", type=int, default=10, help="timed steps per variant in 5.")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="torch threads of 5.'s variants")
    parser.add_argument("--json", type=Path, help="write every figure here")
    parser.add_argument("--internal", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.internal:
        function, *rest = args.internal
        result = run_epoch_variant(rest[0], rest[1], int(rest[2])) if function == "epoch" else paper_step()
        print(json.dumps(result))
        return 0

    store = args.store or bench_store(args.cache, args.costmaps)
    results: dict[str, Any] = {"store": store, "torch": torch.__version__, "threads": 1, "seeds": args.seeds}

    if "epoch" in args.sections:
        print("\n1. one epoch on the fixed store (2nd epoch timed), batched main network vs functional_call loop")
        epochs = [in_subprocess("epoch", v, store, "2") for v in ("batched", "loop")]
        columns = ["variant", "seconds_per_epoch", "samples_per_second", "points_per_sample", "peak_rss_mib"]
        print_table(epochs, [*columns, "epoch_rss_growth_mib"])
        ratio = epochs[1]["seconds_per_epoch"] / epochs[0]["seconds_per_epoch"]
        print(f"   loop / batched time per epoch: {ratio:.2f}")
        results["epoch"] = {"variants": epochs, "loop_over_batched": ratio}

    if "paper" in args.sections:
        print("\n2. paper's Dubins step (batch 16, 100x100 SDF, 16x16x30 points, 4-stage CNN), synthetic targets")
        step = in_subprocess("paper")
        for key, value in step.items():
            print(f"   {key}: {value:.4g}" if isinstance(value, float) else f"   {key}: {value}")
        print(f"   loop / batched per step: {step['loop_seconds_per_step'] / step['batched_seconds_per_step']:.2f}")
        results["paper_step"] = step

    if "speedups" in args.sections:
        print(f"\n3. speed-ups, {args.epochs} epochs each, seeds {args.seeds}: s/epoch and validation after them")
        from orncbf.store import DatasetReader

        points = int(np.prod(DatasetReader(store).layout.patch_shape))
        known: dict[str, tuple[str, dict[str, Any]]] = {
            "baseline": ("baseline", {}),
            "points": (f"points {points // 4}/{points}", {"points_per_sample": points // 4}),
            "half": (f"points {points // 2}/{points}", {"points_per_sample": points // 2}),
            "lean": ("lean head (latent 64)", {"model": {"hyper": {"latent_dim": 64}}}),
            "bf16": ("bf16 hypernetwork CNN", {"precision": "bf16"}),
            "points-bf16": (
                f"points {points // 4}/{points}, bf16",
                {"points_per_sample": points // 4, "precision": "bf16"},
            ),
            "compile": ("torch.compile", {"compile": True}),
            "points-compile": (
                f"points {points // 4}/{points}, torch.compile",
                {"points_per_sample": points // 4, "compile": True},
            ),
        }
        candidates = [known[name] for name in args.candidates]
        runs = [short_runs(store, args.epochs, label, overrides, args.seeds) for label, overrides in candidates]
        print_table(runs, ["label", "seconds_per_epoch_median", *METRICS, "val_occupied_nonnegative"])
        results["speedups"] = runs

    if "features" in args.sections:
        print(f"\n4. input featurisation, {args.epochs} epochs each, seeds {args.seeds}")
        features = []
        for variant in args.variants:
            for label, inputs in (("cos/sin + [-1, 1]", "normalised"), ("raw states", "raw")):
                overrides = {"variant": variant, "model": {"main": {"inputs": inputs}}}
                features.append(short_runs(store, args.epochs, f"{variant}: {label}", overrides, args.seeds))
        print_table(features, ["label", *METRICS, "rmse_between_heading_nodes", "rmse_past_last_heading_node"])
        results["featurisation"] = features

    if "paper-points" in args.sections:
        print(f"\n5. paper's step, all, half and a quarter of the points, {args.repeats} interleaved steps")
        figures = paper_points(args.repeats, threads=tuple(args.threads))
        print(f"   load average before {figures['load_before']}, after {figures['load_after']}")
        for key, value in figures.items():
            if key.startswith("points_"):
                print(f"   {key}: " + ", ".join(f"{k} {v:.4g}" for k, v in value.items()))
        results["paper_points"] = figures
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
