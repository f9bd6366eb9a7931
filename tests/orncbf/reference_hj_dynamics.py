"""A reference for the tests and the solve benchmark: a `ControlAffineDynamics` in
hj_reachability's own form, so `hj.step` and `hj.solve` can run our models (the control
maximises V). The library's solver does not use it (`orncbf.hj_integrator` is its own
fused scheme); the tests compare that scheme with `hj.step` through this adapter, and
`bench/solve_throughput.py` times the common `hj.solve` pattern with it.

One adapter class serves every model because the models are written against the
array module `xp`; the adapter hands them `jax.numpy`. Adapters compare equal when
the wrapped models do, so `hj.step`'s static-argument cache keys on the model's
parameters: rebuilding an adapter for the same robot does not recompile.
"""

from __future__ import annotations

from typing import Any

import hj_reachability as hj
import jax.numpy as jnp

from orncbf.dynamics import ControlAffineDynamics


class HJDynamics(hj.ControlAndDisturbanceAffineDynamics):
    """Wraps a model for the HJB-VI of paper eq. (9): H = max_u ∇V·(f + g u), no disturbance."""

    def __init__(self, model: ControlAffineDynamics) -> None:
        self.model = model
        super().__init__(
            control_mode="max",
            disturbance_mode="min",
            control_space=hj.sets.Box(jnp.asarray(model.control_lower), jnp.asarray(model.control_upper)),
            disturbance_space=hj.sets.Box(jnp.zeros(1), jnp.zeros(1)),
        )

    def open_loop_dynamics(self, state: Any, time: Any) -> Any:
        return self.model.f(state, jnp)

    def control_jacobian(self, state: Any, time: Any) -> Any:
        return self.model.g(state, jnp)

    def disturbance_jacobian(self, state: Any, time: Any) -> Any:
        return jnp.zeros((self.model.state_dim, 1), dtype=state.dtype)

    def optimal_control_and_disturbance(self, state: Any, time: Any, grad_value: Any) -> tuple[Any, Any]:
        # Bang-bang on the state-dependent box (a speed limit narrows it), not the constant one.
        direction = grad_value @ self.model.g(state, jnp)
        lo, hi = self.model.control_bounds(state, jnp)
        return jnp.where(direction < 0, lo, hi), jnp.zeros(1, dtype=state.dtype)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HJDynamics) and other.model == self.model

    def __hash__(self) -> int:
        return hash(("HJDynamics", self.model))
