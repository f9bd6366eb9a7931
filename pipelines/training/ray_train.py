"""`fit` on N Ray Train workers: TorchTrainer, DDP over gloo (CPU) or NCCL (GPU).

Each worker runs the library's `fit` with a `TorchDistributed` collective: it reads
only its slots of every global batch straight from the store (no Ray Data), gradients
are averaged by DDP, and loss and metric sums are all-reduced, so N workers compute
what one process computes. Rank 0 writes the log and the `best`/`last` checkpoints to
`out`; on a multi-node cluster `out` must be a path every node sees (the checkpoint
is written by whichever node holds rank 0). Ray's own run state goes to `out/ray/`.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

from orncbf.store import DatasetReader
from orncbf.training import fit
from orncbf.training.log import LOG_NAME, read_log
from orncbf.training.loop import summary_line
from orncbf.training.run import check_run
from pipelines.ray_cluster import available_cpus, join_or_start
from schemas.train import TrainSpec


def fit_on_ray(
    spec: TrainSpec,
    store_uri: str,
    out: Path,
    *,
    workers: int,
    address: str | None = None,
    resume: bool = False,
    cpus_per_worker: float = 1.0,
    allow_dynamics_import: bool = False,
) -> list[dict[str, Any]]:
    """Train on `workers` Ray workers (a local Ray unless `address`); returns the epoch records of `out`'s log."""
    import ray
    import ray.train
    from ray.train.torch import TorchConfig, TorchTrainer

    out = out.resolve()
    check_run(spec, DatasetReader(store_uri), out, resume, allow_dynamics_import)  # refuse before any worker starts
    connected = connect(address, workers, cpus_per_worker)
    try:
        use_gpu = _use_gpu(spec.device, workers, ray.cluster_resources())
        trainer = TorchTrainer(
            _worker_loop,
            train_loop_config={
                "spec": spec.model_dump(mode="json"),
                "store": store_uri,
                "out": str(out),
                "resume": resume,
                "threads": max(1, int(cpus_per_worker)),
                "allow_dynamics_import": allow_dynamics_import,
            },
            torch_config=TorchConfig(backend="nccl" if use_gpu else "gloo"),
            scaling_config=ray.train.ScalingConfig(
                num_workers=workers, use_gpu=use_gpu, resources_per_worker={"CPU": cpus_per_worker}
            ),
            run_config=ray.train.RunConfig(
                name=spec.name, storage_path=str(out / "ray"), failure_config=ray.train.FailureConfig(max_failures=0)
            ),
        )
        trainer.fit()
    finally:
        if connected:
            ray.shutdown()
    return read_log(out / LOG_NAME)


def connect(address: str | None, workers: int, cpus_per_worker: float) -> bool:
    """`join_or_start`, as datagen and evaluation join: `address`, or an embedded cluster that
    holds the `workers` asked for (this machine's CPUs, or more, oversubscribed, where the
    user asked for more). Rank 0 prints the epoch lines, so the workers' output is forwarded."""
    cpus = max(available_cpus(), math.ceil(workers * cpus_per_worker))
    return join_or_start(address, cpus, worker_logs=True)


def _use_gpu(device: str, workers: int, resources: dict[str, float]) -> bool:
    gpus = resources.get("GPU", 0.0)
    if device == "cuda" and gpus < workers:
        raise ValueError(f"device = 'cuda' with {workers} workers needs {workers} GPUs; the cluster has {gpus:g}")
    return device == "cuda" or (device == "auto" and gpus >= workers)


def _worker_loop(config: dict[str, Any]) -> None:
    """Runs on every Ray Train worker; the process group is already initialised."""
    import ray.train
    import ray.train.torch
    import torch

    from orncbf.training import TorchDistributed

    torch.set_num_threads(config["threads"])
    device = ray.train.torch.get_device()
    collective = TorchDistributed(lambda model: ray.train.torch.prepare_model(model, move_to_device=device), device)
    spec = TrainSpec.model_validate(config["spec"])

    def report(record: dict[str, Any]) -> None:
        if collective.rank == 0:
            print(summary_line(record, spec.epochs), file=sys.stderr, flush=True)
        ray.train.report({k: v for k, v in record.items() if isinstance(v, int | float)})

    result = fit(
        spec,
        DatasetReader(config["store"]),
        config["out"],
        resume=config["resume"],
        collective=collective,
        device=device,
        progress=False,
        on_epoch=report,
        allow_dynamics_import=config["allow_dynamics_import"],
        on_notice=lambda line: print(f"orncbf train: {line}", file=sys.stderr, flush=True),
    )
    if result.calibration_error:
        print(f"orncbf train: warning: {result.calibration_error}", file=sys.stderr, flush=True)
