"""What limits XLA's CPU threads in a worker: measured per thread, in fresh processes."""

import json
import os
import subprocess
import sys

import pytest

from orncbf.xla_cpu import with_cpu_solve_flags
from pipelines.datagen.worker_env import worker_env_vars
from schemas.datagen import WorkerSpec
from tests.pipelines.datagen_stores import REPO

# Runs an elementwise XLA program (what an HJ step is made of) and reports how many threads
# did a fair share of the work, from each thread's CPU ticks in /proc.
PROBE = """
import json, os, sys
from pipelines.datagen.worker_env import limit_jax_threads
mask = os.sched_getaffinity(0)
limited = limit_jax_threads(1) if sys.argv[1] == "limit" else None
import jax, jax.numpy as jnp

def ticks():
    counts = {}
    for thread in os.listdir("/proc/self/task"):
        try:
            fields = open(f"/proc/self/task/{thread}/stat").read().rsplit(")", 1)[1].split()
            counts[thread] = int(fields[11]) + int(fields[12])
        except FileNotFoundError:
            pass
    return counts

step = jax.jit(lambda v: jnp.sin(v) * jnp.cos(v) + v * v)
values = step(jnp.ones((120, 120, 40))).block_until_ready()
before = ticks()
for _ in range(100):
    values = step(values)
values.block_until_ready()
after = ticks()
work = sorted((after[t] - before.get(t, 0) for t in after), reverse=True)
busy = sum(w >= 0.2 * work[0] for w in work)
print(json.dumps({"busy": busy, "limited": limited, "mask_kept": os.sched_getaffinity(0) == mask}))
"""


def probe(mode: str, **env: str) -> dict:
    result = subprocess.run(
        [sys.executable, "-c", PROBE, mode],
        env={**os.environ, "PYTHONPATH": str(REPO), **env},
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 CPUs to tell 1 thread from many")
def test_the_affinity_at_backend_creation_sizes_xlas_pool_and_env_vars_do_not() -> None:
    unlimited = probe("none", OMP_NUM_THREADS="1", XLA_FLAGS="--xla_cpu_multi_thread_eigen=false")
    assert unlimited["busy"] >= 2  # the usual thread knobs leave XLA on several threads
    limited = probe("limit")
    assert limited == {"busy": 1, "limited": True, "mask_kept": True}  # one thread, placed anywhere


def test_runtime_env_variables_follow_the_worker_spec() -> None:
    cpu = worker_env_vars(WorkerSpec(num_cpus=2))
    assert cpu["OMP_NUM_THREADS"] == "2" and cpu["JAX_PLATFORMS"] == "cpu"
    assert cpu["XLA_FLAGS"] == with_cpu_solve_flags("--xla_force_host_platform_device_count=1")
    gpu = worker_env_vars(WorkerSpec(num_cpus=1, num_gpus=0.5, jax_threads=3))
    assert gpu["OMP_NUM_THREADS"] == "3" and gpu["JAX_PLATFORMS"] == "cuda"
    assert gpu["XLA_PYTHON_CLIENT_PREALLOCATE"] == "false"
