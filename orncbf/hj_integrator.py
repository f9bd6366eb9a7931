"""Fused Lax-Friedrichs time stepping for time-invariant control-affine dynamics.

hj_reachability evaluates the dynamics, the optimal control, the dissipation
coefficients and the CFL bound at every node in every Runge-Kutta stage, through
nested vmaps over small trailing axes. For our models all of these depend on the
state only, so they are computed once per grid here, kept as one grid-shaped array
per coefficient (or a Python float when constant, or dropped when zero), and each
stage reduces to fused elementwise arithmetic around hj_reachability's own upwind
derivative schemes. The result is hj_reachability's scheme, step for step:

    H(x, p) = p·f(x) + Σ_j max(lo_j(x) c_j, hi_j(x) c_j),  c = pᵀ g(x)   (control maximises)
    Ĥ = H(x, (p⁻ + p⁺)/2) + ½ Σ_i α_i(x) (p⁺_i − p⁻_i),  α_i = |f_i| + Σ_j |g_ij| |u_j|max
    V(t − Δt) = V(t) + Δt Ĥ   (one Euler stage backwards in time; TVD-RK combines stages)

with the HJB-VI postprocessor V ← min(V, F) after each full step, as hj applies its
value postprocessor. The step Δt is hj's CFL step, constant because α is.
Tests compare it with `hj.step` on the same problem.

The upwind derivatives p⁻, p⁺ are hj's own scheme called through its grid
(`upwind="hj_reachability"`), or for WENO3 (the `high` preset) `orncbf.upwind.weno3`,
the same formulas sliced per axis (`upwind="orncbf"`, several times less CPU per step).
A coefficient that varies along some axes only (Dubins: θ; double integrator: vx, vy)
is kept with size 1 along the others, so a step reads θ-long vectors, not grid arrays.

Transport dims. Along a dim no control moves (px, py of both robots) α_i = |f_i|, and the
Lax-Friedrichs term f_i (p⁻ + p⁺)/2 + |f_i| (p⁺ − p⁻)/2 is exactly f_i p⁺ where f_i > 0 and
f_i p⁻ elsewhere; the sliced kernel computes that one derivative (`orncbf.upwind.weno3_upwind`,
one WENO blend instead of two): equal to float32 rounding, 1.2–1.45× less CPU per
double-integrator step (docs/benchmarks.md).

Positional edges (`SolverSettings.position_boundary`). The ghost nodes beyond px, py are
hj's extrapolation of V away from zero by default; the sliced kernel can instead extend V
by fixed offsets from its edge values: zero ("constant") or the steps of hj's
extrapolation of F ("along_failure"), computed from F once per step (`ghosts`).

Layout. With the sliced kernel the steps run on the array transposed so that px, py are
the last axes, (θ, px, py) or (vx, vy, px, py): XLA vectorises along the innermost axis,
and 100 positional nodes fill 16-lane vectors where 30 headings leave half a vector to a
scalar remainder (1.4× less CPU per Dubins step). `advance` transposes in and out once per
call; its arguments and result are in the grid's layout.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from orncbf.dynamics import ControlAffineDynamics
from orncbf.grid import StateGrid
from orncbf.solver_settings import PositionBoundary, Upwind
from orncbf.upwind import PAD, GhostOffsets, ghost_offsets, weno3, weno3_upwind

Coefficient = Any  # a jax array broadcastable to the grid, a Python float, or None for zero


def _shrink(array: np.ndarray) -> np.ndarray:
    """The array with size 1 along every axis it does not vary on (it broadcasts back)."""
    for axis in range(array.ndim):
        first = np.take(array, [0], axis=axis)
        if np.all(array == first):
            array = first
    return array


def _compact(array: np.ndarray) -> Coefficient:
    """None if all zero, a float if constant, else a float32 device array, shrunk."""
    if not np.any(array):
        return None
    flat = array.reshape(-1)
    if np.all(flat == flat[0]):
        return float(flat[0])
    return jnp.asarray(_shrink(array), dtype=jnp.float32)


def _compact_mask(mask: np.ndarray) -> Any:
    """A boolean mask as a Python bool if constant, else a boolean device array, shrunk."""
    flat = mask.reshape(-1)
    if np.all(flat == flat[0]):
        return bool(flat[0])
    return jnp.asarray(_shrink(mask))


class FusedLaxFriedrichs:
    """One backward Euler stage Ĥ(V) and TVD-RK steps of fixed size for one (dynamics, grid)."""

    def __init__(
        self,
        dynamics: ControlAffineDynamics,
        grid: StateGrid,
        accuracy_settings: Any,
        cfl: float,
        upwind: Upwind = "orncbf",
        position_boundary: PositionBoundary = "away_from_zero",
    ) -> None:
        # Our sliced kernel exists for WENO3 only; other presets keep hj's schemes (and its layout).
        self.sliced_weno3 = upwind == "orncbf" and accuracy_settings.upwind_scheme is _hj_weno3()
        n = dynamics.state_dim
        self.layout = (*range(2, n), 0, 1) if self.sliced_weno3 else tuple(range(n))  # grid axis at each axis
        self.derivative_axes = [self.layout.index(i) for i in range(n)]  # where state dim i lies in the layout
        states = np.transpose(grid.states(), (*self.layout, n))
        drift = dynamics.f(states)  # (*layout shape, n)
        jacobian = dynamics.g(states)  # (*shape, n, m)
        lower, upper = dynamics.control_bounds(states)  # (*shape, m)
        magnitude = np.maximum(np.abs(dynamics.control_lower), np.abs(dynamics.control_upper))
        dissipation = np.abs(drift) + np.einsum("...nm,m->...n", np.abs(jacobian), magnitude)
        m = dynamics.control_dim
        self.drift = [_compact(drift[..., i]) for i in range(n)]
        self.jacobian = [[_compact(jacobian[..., i, j]) for j in range(m)] for i in range(n)]
        self.lower = [_compact(lower[..., j]) for j in range(m)]
        self.upper = [_compact(upper[..., j]) for j in range(m)]
        self.dissipation = [_compact(dissipation[..., i]) for i in range(n)]
        # Dims no control moves (px, py of both robots), with where their drift points forward:
        # the sliced kernel computes only the one-sided derivative the drift selects there.
        self.transport: dict[int, Any] = {
            i: _compact_mask(drift[..., i] > 0)
            for i in range(n)
            if self.sliced_weno3 and self.drift[i] is not None and all(g is None for g in self.jacobian[i])
        }
        # hj's CFL bound: Δt = CFL / max_x Σ_i α_i(x) / Δx_i (its dissipation is state-only here)
        self.time_step = float(cfl / np.max(np.sum(dissipation / np.asarray(grid.spacings), axis=-1)))
        self.hj_grid = grid.to_hj()
        self.spacings = grid.spacings
        self.periodic_dims = grid.periodic_dims
        self.position_boundary = position_boundary
        self.upwind_scheme = accuracy_settings.upwind_scheme
        self.order = _RK_ORDER[accuracy_settings.time_integrator.__name__]

    def ghosts(self, failure: jax.Array) -> list[GhostOffsets | None]:
        """Per state dim, the ghost nodes' offsets from the ends of V (None: hj's extrapolation):
        px, py (dims 0, 1) follow `position_boundary`, the other dims hj's (failure in the layout)."""
        offsets: list[GhostOffsets | None] = [None] * failure.ndim
        for i in (0, 1):
            if self.position_boundary == "constant":
                offsets[i] = ([0.0] * PAD, [0.0] * PAD)
            elif self.position_boundary == "along_failure":
                offsets[i] = ghost_offsets(failure, self.derivative_axes[i])
        return offsets

    def upwind_derivatives(
        self, values: jax.Array, ghosts: list[GhostOffsets | None] | None = None
    ) -> tuple[list[Any], list[Any]]:
        """(p⁻_i, p⁺_i) per state dim i, each shaped like `values` (in the layout); None for the
        transport dims of the sliced kernel, whose one derivative `rate` takes itself."""
        ghosts = ghosts or [None] * values.ndim
        if self.sliced_weno3:
            pairs = [
                (None, None)
                if i in self.transport
                else weno3(values, axis, spacing, i in self.periodic_dims, ghosts[i])
                for i, (axis, spacing) in enumerate(zip(self.derivative_axes, self.spacings, strict=True))
            ]
            return [left for left, _ in pairs], [right for _, right in pairs]
        left, right = self.hj_grid.upwind_grad_values(self.upwind_scheme, values)  # (*shape, n) each
        return [left[..., i] for i in range(values.ndim)], [right[..., i] for i in range(values.ndim)]

    def rate(self, values: jax.Array, ghosts: list[GhostOffsets | None] | None = None) -> jax.Array:
        """Ĥ at every node: dV/dτ in backward time τ = −t (values in the layout)."""
        ghosts = ghosts or [None] * values.ndim
        left, right = self.upwind_derivatives(values, ghosts)
        hamiltonian: Any = 0.0
        diffusion: Any = 0.0
        switching: list[Any] = [0.0] * len(self.lower)
        for i, (drift_i, jacobian_i, alpha_i) in enumerate(
            zip(self.drift, self.jacobian, self.dissipation, strict=True)
        ):
            if i in self.transport:
                # No control along dim i, so α_i = |f_i| and the Lax-Friedrichs term is exact
                # upwinding: f_i (p⁻ + p⁺)/2 + |f_i| (p⁺ − p⁻)/2 = f_i p⁺ if f_i > 0, else f_i p⁻.
                axis, periodic = self.derivative_axes[i], i in self.periodic_dims
                upwind = weno3_upwind(values, axis, self.spacings[i], periodic, self.transport[i], ghosts[i])
                hamiltonian = hamiltonian + drift_i * upwind
                continue
            gradient_i = (left[i] + right[i]) / 2
            if drift_i is not None:
                hamiltonian = hamiltonian + gradient_i * drift_i
            for j, g_ij in enumerate(jacobian_i):
                if g_ij is not None:
                    switching[j] = switching[j] + gradient_i * g_ij
            if alpha_i is not None:
                diffusion = diffusion + alpha_i * (right[i] - left[i])
        for c_j, lo_j, hi_j in zip(switching, self.lower, self.upper, strict=True):
            lo_term = 0.0 if lo_j is None else lo_j * c_j
            hi_term = 0.0 if hi_j is None else hi_j * c_j
            hamiltonian = hamiltonian + jnp.maximum(lo_term, hi_term)
        return hamiltonian + diffusion / 2

    def step(self, values: jax.Array, failure: jax.Array) -> jax.Array:
        """One TVD-RK step of size Δt backwards, then V ← min(V, F) (hj's formulas; in the layout)."""
        dt = self.time_step
        ghosts = self.ghosts(failure)
        v1 = values + dt * self.rate(values, ghosts)
        if self.order == 1:
            combined = v1
        elif self.order == 2:
            v2 = v1 + dt * self.rate(v1, ghosts)
            combined = (values + v2) / 2
        else:
            v2 = v1 + dt * self.rate(v1, ghosts)
            v_half = 0.75 * values + 0.25 * v2
            v_three_halves = v_half + dt * self.rate(v_half, ghosts)
            combined = values / 3 + 2 * v_three_halves / 3
        return jnp.minimum(combined, failure)

    def advance(self) -> Callable[[jax.Array, jax.Array, jax.Array], jax.Array]:
        """`(values, failure, steps) -> values` after `steps` steps (a traced count), grid layout."""
        inverse = tuple(int(k) for k in np.argsort(self.layout))

        def advance(values: jax.Array, failure: jax.Array, steps: jax.Array) -> jax.Array:
            inner_failure = jnp.transpose(failure, self.layout)
            inner = jnp.transpose(values, self.layout)
            inner = jax.lax.fori_loop(0, steps, lambda _, v: self.step(v, inner_failure), inner)
            return jnp.transpose(inner, inverse)

        return advance


def _hj_weno3() -> Any:
    from hj_reachability.finite_differences import upwind_first

    return upwind_first.WENO3


_RK_ORDER = {
    "first_order_total_variation_diminishing_runge_kutta": 1,
    "second_order_total_variation_diminishing_runge_kutta": 2,
    "third_order_total_variation_diminishing_runge_kutta": 3,
}
