"""DCBF-MPC (Zeng et al. 2021, "Safety-critical model predictive control with discrete-time
control barrier function"): SDF-MPC with the discrete-time CBF condition

    h(x_{k+1}) ≥ (1 − γ) h(x_k),   k = 0..N−1,   h = d̂(p) − margin,

in place of d̂(p_k) ≥ margin, so the predicted h may shrink by at most a factor (1 − γ) per
step: γ = 1 gives back the plain SDF constraint from k = 1 on, a small γ keeps the plan away
from obstacles before it reaches them. h is offset by the margin so that h ≥ 0 is the same
safe set as SDF-MPC's. From a state with h(x_0) < 0 the condition still admits a plan that
recovers at rate γ, where SDF-MPC's constraint at p_1 may be infeasible.
"""

from __future__ import annotations

from typing import Any

from orncbf.evaluation.sdf_mpc import SDFMPC


class DCBFMPC(SDFMPC):
    """SDF-MPC with the discrete-time CBF constraint (module docstring); γ = settings.gamma."""

    name = "dcbf_mpc"

    def obstacle_constraints(self, h: list[Any]) -> list[Any]:
        decay = 1.0 - self.settings.gamma
        return [h[k + 1] - decay * h[k] for k in range(len(h) - 1)]
