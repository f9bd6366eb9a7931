"""How many threads a worker's solver gets, so that workers do not oversubscribe cores.

What limits XLA on CPU (measured with jax 0.10 on this machine; see the test): XLA
sizes its CPU thread pool from the process's CPU affinity mask when the backend is
created, and ignores OMP_NUM_THREADS, `--xla_cpu_multi_thread_eigen=false` and
`intra_op_parallelism_threads` for the elementwise fusions an HJ step is made of. So a
worker narrows its affinity to `threads` CPUs, creates the JAX backend, and then gives
every thread the full mask back: the pool keeps its size, and the OS stays free to
place the threads on whichever cores are idle (pinning workers to fixed cores would
need coordination Ray does not offer, and collides with other processes on the node).

The environment variables go into the Ray `runtime_env` and so reach the worker before
it imports anything: one CPU device for XLA, BLAS/OpenMP pools of the same size, and
the platform (CPU, or CUDA without preallocating the GPU, so fractional GPUs can share).
On the CPU they also carry `orncbf.xla_cpu`'s solve flags (512-bit vectors where the CPU has
them: 1.2–1.4× less CPU per paper Dubins sample on this workplace's AMD EPYC).
"""

from __future__ import annotations

import os
import sys

from orncbf.xla_cpu import with_cpu_solve_flags
from schemas.datagen import WorkerSpec


def worker_env_vars(workers: WorkerSpec) -> dict[str, str]:
    threads = str(workers.threads)
    env = {
        "OMP_NUM_THREADS": threads,
        "OPENBLAS_NUM_THREADS": threads,
        "MKL_NUM_THREADS": threads,
        "XLA_FLAGS": "--xla_force_host_platform_device_count=1",
    }
    if workers.num_gpus > 0:
        env.update({"JAX_PLATFORMS": "cuda", "XLA_PYTHON_CLIENT_PREALLOCATE": "false"})
    else:
        env["JAX_PLATFORMS"] = "cpu"
        env["XLA_FLAGS"] = with_cpu_solve_flags(env["XLA_FLAGS"])
    return env


def limit_jax_threads(threads: int) -> bool:
    """Create the JAX backend with an XLA CPU pool of `threads` threads; False if JAX was already
    imported in this process (its pool may exist, so the limit cannot be applied)."""
    if "jax" in sys.modules:
        return False
    allowed = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    if allowed is None or threads >= len(allowed):
        import jax

        jax.devices()
        return True
    os.sched_setaffinity(0, sorted(allowed)[:threads])
    try:
        import jax
        import jax.numpy as jnp

        jax.devices()  # the backend (and its thread pool) is created now, under the narrow mask
        jnp.zeros(()).block_until_ready()
    finally:
        for thread_id in os.listdir("/proc/self/task"):
            try:
                os.sched_setaffinity(int(thread_id), allowed)
            except (ProcessLookupError, PermissionError):  # a thread that ended meanwhile
                continue
    return True
