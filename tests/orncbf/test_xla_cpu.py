"""The CPU solve flags: added to a process's XLA_FLAGS, and known to the installed XLA."""

import os
import subprocess
import sys

from orncbf.xla_cpu import CPU_SOLVE_FLAGS, with_cpu_solve_flags

PROGRAM = "import jax, jax.numpy as jnp; print(float(jax.jit(lambda v: (v * v).sum())(jnp.ones(64))))"


def test_the_flags_are_added_beside_others_and_a_flag_already_set_is_kept():
    assert with_cpu_solve_flags() == " ".join(CPU_SOLVE_FLAGS)
    kept = with_cpu_solve_flags("--xla_force_host_platform_device_count=1")
    assert kept.split() == ["--xla_force_host_platform_device_count=1", *CPU_SOLVE_FLAGS]
    assert with_cpu_solve_flags("--xla_cpu_prefer_vector_width=256") == "--xla_cpu_prefer_vector_width=256"


def run_with(xla_flags: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "XLA_FLAGS": xla_flags, "JAX_PLATFORMS": "cpu"}
    return subprocess.run([sys.executable, "-c", PROGRAM], env=env, capture_output=True, text=True, timeout=120)


def test_a_process_started_with_the_flags_runs_jax_programs():
    # XLA aborts on a flag it does not know (a JAX upgrade that drops one would stop every worker).
    assert run_with("--xla_cpu_no_such_flag=1").returncode != 0
    done = run_with(with_cpu_solve_flags())
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "64.0"
