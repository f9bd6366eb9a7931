"""Dataset-generation throughput: the Ray pipeline on 1 and 2 local workers against the
single-process library loop, on the same scaled-down spec; and bytes per sample stored.

Each configuration writes a fresh store twice: cold (worker processes start, import JAX
and compile: once per process) and warm (the same spec again, every solver already
compiled: the rate of a long job). The embedded cluster's start is timed apart, since
a long job pays it once.

Bytes per sample: everything in the store (every array, the metadata) over the number
of samples, against the same fields held raw as float32.

    python bench/datagen_throughput.py                     # Dubins, 30×30×18, 16 costmaps
    python bench/datagen_throughput.py --costmaps 16 --json /tmp/datagen.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import ray

from pipelines.datagen.job import run_job
from pipelines.datagen.plan import JobPlan
from pipelines.datagen.validation import parse_spec
from schemas.datagen import JobSpec, WorkerSpec
from schemas.spec_file import read_spec_file

SPECS = Path(__file__).resolve().parents[1] / "specs"


def bench_spec(costmaps: int, cells: int, headings: int, resolution: float) -> dict:
    """The tiny Dubins preset scaled up towards the paper grid: one costmap per shard, so 2 workers can share."""
    data = read_spec_file(SPECS / "dubins_tiny.yaml")
    data["name"] = "datagen_throughput"
    data["grid"] = {"shape": [cells, cells, headings], "patch": [16, 16]}
    data["costmaps"].update(count=costmaps, size_m=round(cells * resolution, 6), resolution=resolution)
    data["shards"] = {"size": 1}
    return data


def store_bytes(root: Path) -> int:
    return sum(path.stat().st_size for path in root.rglob("*") if path.is_file())


def raw_float32_bytes(plan: JobPlan) -> int:
    """One sample's fields as float32: occupancy and SDF (H·W each), the value patch, 6 scalars."""
    layout = plan.layout
    cells = int(np.prod(layout.costmap_shape))
    return 4 * (2 * cells + int(np.prod(layout.patch_shape)) + 6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--costmaps", type=int, default=16)
    parser.add_argument("--cells", type=int, default=30, help="cells per side = positional nodes")
    parser.add_argument("--headings", type=int, default=18, help="θ nodes (even, not divisible by 4: 2 solves)")
    parser.add_argument("--resolution", type=float, default=0.12)
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()

    spec = parse_spec(bench_spec(args.costmaps, args.cells, args.headings, args.resolution))
    plan = JobPlan.from_spec(spec)
    samples = plan.layout.num_samples
    scratch = Path(tempfile.mkdtemp(prefix="datagen_bench_"))
    print(f"# {spec.dynamics.name} grid {list(spec.grid.shape)} @ {spec.costmaps.resolution} m, {spec.costmaps.count}")
    print(f"# costmaps × {spec.augment_factor} = {samples} samples, {plan.solves_per_costmap} solves per costmap")
    print(f"# {platform.machine()} cores={os.cpu_count()} load average {os.getloadavg()[0]:.1f} (shared machine)")
    figures: dict = {"spec": spec.model_dump(mode="json"), "samples": samples, "runs": {}}

    def record(label: str, seconds: float, store: Path) -> None:
        rate = 3600.0 * samples / seconds
        figures["runs"][label] = {"seconds": seconds, "samples_per_hour": rate}
        print(f"{label:>33}: {seconds:7.1f} s  {rate:9.0f} samples/h")

    def timed_runs(label: str, job_spec: JobSpec, **how: object) -> None:
        """A cold run (worker start, imports, compile) and then a warm one (solvers held), each on a fresh store."""
        for phase in ("cold", "warm"):
            store = scratch / f"{label}-{phase}".replace(" ", "_").replace(",", "").replace("×", "x")
            start = time.perf_counter()
            report = run_job(job_spec, str(store), progress=False, **how)  # type: ignore[arg-type]
            assert report.complete
            record(f"{label} ({phase})", time.perf_counter() - start, store)

    try:
        # Ray first: its cluster forks before this process has imported JAX.
        for workers, cpus_per_worker in ((1, 1), (1, 2), (2, 1)):
            start = time.perf_counter()
            ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
            figures.setdefault("cluster_start_s", []).append(time.perf_counter() - start)
            # workers.num_cpus sets the reservation and (by default) the XLA threads of each worker
            job_spec = spec.model_copy(update={"workers": WorkerSpec(num_cpus=cpus_per_worker)})
            timed_runs(f"ray, {workers} worker × {cpus_per_worker} thread", job_spec, workers=workers)
            ray.shutdown()
        timed_runs("library loop", spec, in_process=True)  # XLA on every core of this process

        runs = figures["runs"]
        for label, run in runs.items():
            library = runs[f"library loop {label.rsplit(' ', 1)[1]}"]  # the same phase
            run["vs_library_loop"] = run["samples_per_hour"] / library["samples_per_hour"]
        print("vs the library loop, same phase:", {k: round(v["vs_library_loop"], 2) for k, v in runs.items()})
        print("embedded cluster start (s):", [round(t, 1) for t in figures["cluster_start_s"]])

        stored = store_bytes(scratch / "library_loop-warm") / samples
        raw = raw_float32_bytes(plan)
        figures["bytes_per_sample"] = {"stored": stored, "raw_float32": raw, "ratio": stored / raw}
        print(f"bytes per sample: {stored:.0f} stored vs {raw} raw float32 ({stored / raw:.3f}×)")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
