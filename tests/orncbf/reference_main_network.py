"""A reference for the tests and the training benchmark: the main network as a plain
`nn.Module` with its own parameters, one observation at a time.

The library evaluates every observation's main network in one batched call
(`orncbf.model.main_network`) and the robot runs the numpy one (`orncbf.runtime`); this
module is the obviously-correct form both are compared with (the tests), and the
per-observation `functional_call` loop `bench/train_throughput.py` times the batched
call against.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from orncbf.model import MainNetworkSpec


class PlainMainNetwork(nn.Module):
    """The main network as a plain module (SIREN init); `params=` overrides its parameters."""

    def __init__(self, spec: MainNetworkSpec) -> None:
        super().__init__()
        self.spec = spec
        self.layers = nn.ModuleList(nn.Linear(fan_in, fan_out) for fan_in, fan_out in spec.layer_sizes)
        with torch.no_grad():
            for name, parameter in self.named_parameters():
                bound = math.sqrt(3 * spec.target_variance(name))  # U(±b) has variance b²/3
                parameter.uniform_(-bound, bound)

    def forward(self, features: torch.Tensor, params: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """features (N, F) -> z (N,), with this module's parameters or `params` (unbatched)."""
        params = dict(self.named_parameters()) if params is None else params
        a = features
        for k in range(len(self.layers)):
            a = F.linear(a, params[f"layers.{k}.weight"], params[f"layers.{k}.bias"])
            if k < len(self.layers) - 1:
                a = torch.sin(a)
        return a.squeeze(-1)
