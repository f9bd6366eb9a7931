"""Joining a Ray cluster, or starting the embedded one, the same way for every pipeline."""

from __future__ import annotations

import logging
import os

# Tasks and actors return a few numbers (the arrays go to the store or the results file), so
# the embedded cluster's object store stays small instead of taking 30 % of memory.
EMBEDDED_OBJECT_STORE_BYTES = 256 * 2**20


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask, where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def join_or_start(address: str | None, num_cpus: int, *, worker_logs: bool = False) -> bool:
    """Join `address`, or start an embedded local cluster of `num_cpus` CPUs.

    Returns whether this call connected (and so should disconnect): an already connected
    driver (e.g. a test's cluster) is used as is. "local" forces a new embedded cluster even
    where `ray start` left one (or `RAY_ADDRESS` names one) that a bare `ray.init()` would
    join. `worker_logs` forwards the workers' stdout/stderr to this driver, for programs
    whose progress lines are printed by a worker (Ray Train's rank 0); the others print
    their own and keep the workers' quiet.
    """
    import ray  # here, so that `available_cpus` is importable where Ray is not installed

    if ray.is_initialized():
        return False
    if address is not None:
        ray.init(address=address, logging_level=logging.WARNING, log_to_driver=worker_logs)
        return True
    ray.init(
        address="local",
        num_cpus=num_cpus,
        include_dashboard=False,
        object_store_memory=EMBEDDED_OBJECT_STORE_BYTES,
        logging_level=logging.WARNING,
        log_to_driver=worker_logs,
    )
    return True
