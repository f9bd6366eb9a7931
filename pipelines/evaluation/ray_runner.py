"""Scenarios in parallel on Ray: one actor per worker builds the filters once (checkpoint
loads, the oracle's compiled solver), then runs (set, scenario, filter) items as they come.

Each actor gets one CPU and one thread for torch, BLAS and XLA, so `num_cpus` workers
share the machine without oversubscribing it. Items are ordered slowest filter first
(the oracle solves an HJ problem per observation), which keeps the tail short.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import ray

from orncbf.evaluation import FILTERS, Evaluation, LearnedSource
from orncbf.evaluation.filters import run_cost
from orncbf.evaluation.methods import run_labels
from pipelines.ray_cluster import available_cpus, join_or_start
from schemas.evaluation import EvaluationSpec

WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "XLA_FLAGS": "--xla_force_host_platform_device_count=1",
    "JAX_PLATFORMS": "cpu",
}
Item = tuple[str, int, str, bool]  # (set, scenario index, filter, keep the series for figures)


def work_items(spec: EvaluationSpec, filters: Sequence[str]) -> list[Item]:
    """Every (set, index, filter) to run, slowest filter first; the oracle only on its `scenarios`."""
    items = []
    for name in run_labels(filters, spec.mpc.horizons):  # a method with an MPC planner once per horizon
        kind = FILTERS.get(name)  # None for `method@N<horizon>`
        for scenario_set in spec.sets:
            count = scenario_set.count
            if kind is not None and kind.solves_hj and spec.oracle.scenarios is not None:
                count = min(count, spec.oracle.scenarios)
            for index in range(count):
                items.append((scenario_set.name, index, name, index < spec.trajectory_plots))
    return sorted(items, key=lambda item: run_cost(item[2]))


class EvaluationWorker:
    """Holds one `Evaluation`; `run` is one item."""

    def __init__(
        self, spec_json: str, sources: Mapping[str, tuple[str, bool, str | None]], filters: Sequence[str]
    ) -> None:
        import torch

        torch.set_num_threads(1)
        if any(FILTERS[name].solves_hj for name in filters if name in FILTERS):
            from pipelines.datagen.worker_env import limit_jax_threads

            limit_jax_threads(1)
        spec = EvaluationSpec.model_validate_json(spec_json)
        learned = {name: LearnedSource(uri, server, token) for name, (uri, server, token) in sources.items()}
        self.evaluation = Evaluation(spec, learned, filters)

    def run(self, item: Item) -> dict[str, Any]:
        set_name, index, name, keep_series = item
        return self.evaluation.run(set_name, index, name, keep_series=keep_series)


def connect(address: str | None, workers: int | None) -> bool:
    """Join `address`, or start an embedded cluster with `workers` CPUs (default: this machine's)."""
    return join_or_start(address, workers or available_cpus())


def run_on_ray(
    spec: EvaluationSpec,
    sources: Mapping[str, LearnedSource],
    filters: Sequence[str],
    items: Sequence[Item],
    workers: int | None,
    on_result: Callable[[dict[str, Any]], None] = lambda result: None,
) -> list[dict[str, Any]]:
    """Every item on the connected cluster with `workers` actors (default: one per cluster CPU)."""
    count = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    count = max(1, min(count, len(items)))
    actor = ray.remote(num_cpus=1)(EvaluationWorker).options(runtime_env={"env_vars": WORKER_ENV})
    plain = {name: (source.uri, source.server, source.token) for name, source in sources.items()}
    pool = ray.util.ActorPool([actor.remote(spec.model_dump_json(), plain, list(filters)) for _ in range(count)])
    results = []
    for result in pool.map_unordered(lambda worker, item: worker.run.remote(item), list(items)):
        results.append(result)
        on_result(result)
    return results


def run_in_process(
    spec: EvaluationSpec,
    sources: Mapping[str, LearnedSource],
    filters: Sequence[str],
    items: Sequence[Item],
    on_result: Callable[[dict[str, Any]], None] = lambda result: None,
) -> Iterator[dict[str, Any]]:
    """The same items in this process, one after another (no Ray)."""
    evaluation = Evaluation(spec, sources, filters)
    for set_name, index, name, keep_series in items:
        result = evaluation.run(set_name, index, name, keep_series=keep_series)
        on_result(result)
        yield result
