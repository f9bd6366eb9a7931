"""XLA flags for a process that solves HJ problems on the CPU (they act when JAX's backend starts).

XLA's CPU compiler asks LLVM for 256-bit vectors by default, also on CPUs with AVX-512. The
HJ step is long elementwise loops over float32 (`orncbf.hj_integrator`), and on this
workplace's AMD EPYC (Zen 4) 512-bit vectors take 1.2–1.4× less CPU per paper Dubins sample
(docs/benchmarks.md); on a CPU without AVX-512 the preference has nothing to act on. Values can
differ from a 256-bit build by float32 rounding.

XLA reads XLA_FLAGS once, when the backend is created, and aborts on a flag it does not know:
a process gets these through its environment before it imports JAX (`with_cpu_solve_flags`;
the datagen workers' `runtime_env` does it).
"""

from __future__ import annotations

CPU_SOLVE_FLAGS = ("--xla_cpu_prefer_vector_width=512",)


def with_cpu_solve_flags(xla_flags: str = "") -> str:
    """`xla_flags` (an XLA_FLAGS value) with the CPU solve flags added where it does not set them."""
    flags = xla_flags.split()
    names = {flag.split("=", 1)[0] for flag in flags}
    return " ".join(flags + [flag for flag in CPU_SOLVE_FLAGS if flag.split("=", 1)[0] not in names])
