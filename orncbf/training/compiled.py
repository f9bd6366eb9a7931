"""`torch.compile` of the training forward: what a spec's `compile: true` does.

Inductor fuses the main network's sines, their backward and the elementwise tail (d̂, the
loss) into generated loops, and the CNN's pointwise ops into their neighbours: a paper-size
float32 step takes 0.70–0.87 of the eager library step on one CPU thread, the same numbers up
to rounding (docs/benchmarks.md, "Training, paper size: the step itself"). The price is the
compile, 20–65 s here, once per run and batch shape (the last, smaller batch of an epoch is
one more), less from inductor's on-disk cache on a rerun. Only the module's
`__call__` is compiled: validation, calibration and payloads call `emit`/`evaluate` eagerly.
"""

from __future__ import annotations

import importlib.util
import shutil

import torch
from torch import nn


class CompileError(ValueError):
    """A compiled run this machine or this run's layout cannot take."""


def check_compilable(device: torch.device, world_size: int) -> None:
    """Refuse, in one line, a compiled run that would fail at its first step."""
    if world_size > 1:
        raise CompileError(
            f"compile = true trains one process only (this run has {world_size} workers); set compile: false"
        )
    if device.type == "cpu" and not any(shutil.which(c) for c in inductor_cpp_compilers()):
        raise CompileError(
            "compile = true needs a C++ compiler for torch.compile on the CPU (inductor looks for "
            f"{' or '.join(inductor_cpp_compilers())}); install one or set compile: false"
        )
    if device.type == "cuda" and importlib.util.find_spec("triton") is None:
        raise CompileError("compile = true on CUDA needs triton (pip install triton); install it or set compile: false")


def inductor_cpp_compilers() -> list[str]:
    """The compilers inductor's CPU backend tries, in its own configuration ($CXX, else g++ on Linux)."""
    from torch._inductor import config

    return [c for c in config.cpp.cxx if c]


def compile_training_forward(model: nn.Module) -> None:
    """Compile `model.__call__` in place (its state_dict keys stay as they are), one graph per input shape."""
    model.compile(dynamic=False)
