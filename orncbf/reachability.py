"""Converged HJ value functions for one costmap at a time (or a batch), one compile each.

Solves the HJB-VI of paper eq. (9), min{∂V/∂t + H, F − V} = 0 with V(x, 0) = F(x),
backwards from T = 0. The variational inequality enters as the value
postprocessor V ← min(V, F) after every Runge-Kutta step. F is the conservative
SDF of `orncbf.sdf` at the positional nodes, constant along the other dims.

Time stepping is hj_reachability's Lax-Friedrichs scheme with its upwind
derivatives and TVD Runge-Kutta, fused for time-invariant control-affine models
(`orncbf.hj_integrator`; several times faster per step than `hj.step` on CPU), the
`high` preset's WENO3 computed by `orncbf.upwind` (hj's formulas, sliced per axis).

Compiles. F is an argument of the jitted window function, never a closure
constant (a fresh `min(V, F)` closure per costmap is what makes `hj.step`
recompile), so the solver compiles once per (dynamics, grid, settings) — see
`solver_for`.

Convergence is detected, not assumed: every `window` seconds of backward time the
largest |ΔV| over the stored region (the central positional patch, other dims
whole) is compared with `tolerance`; the solve stops there or at `max_time`.
Values far from the patch may still drift (the grid boundary extrapolates); they
are not stored. On the double integrator's paper grid they never settle under hj's
extrapolation, and the patch with them (`SolverSettings.position_boundary`).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from orncbf.dynamics import ControlAffineDynamics
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.hj_integrator import FusedLaxFriedrichs
from orncbf.solver_settings import ACCURACIES, Accuracy, SolverSettings

__all__ = ["ACCURACIES", "Accuracy", "ReachabilitySolver", "SolveResult", "SolverSettings", "solver_for"]


@dataclass(frozen=True)
class SolveResult:
    """A converged (or capped) value function on the full grid."""

    value: np.ndarray  # (*grid.shape) float32
    converged: bool
    final_time: float  # ≤ 0: how far back the solve went (s)
    last_delta: float  # max |ΔV| on the patch over the last window (m)
    seconds: float  # wall time of this solve (for a batch: its share)


class ReachabilitySolver:
    """A compiled solver for one (dynamics, grid, settings); feed it SDFs as arrays."""

    def __init__(self, dynamics: ControlAffineDynamics, grid: StateGrid, settings: SolverSettings) -> None:
        if grid.ndim != dynamics.state_dim:
            raise ValueError(f"grid has {grid.ndim} dims but {dynamics.name} has {dynamics.state_dim} states")
        self.dynamics = dynamics
        self.grid = grid
        self.settings = settings
        self.patch_slices = central_patch_slices(grid.shape, settings.patch)
        integrator = FusedLaxFriedrichs(
            dynamics, grid, settings.to_hj(), settings.cfl, settings.upwind, settings.position_boundary
        )
        self.integrator = integrator
        self.time_step = integrator.time_step
        # Windows of whole CFL steps, so every check lands on a step boundary.
        self.steps_per_window = max(1, round(settings.window / self.time_step))
        self.max_steps = int(np.ceil(settings.max_time / self.time_step - 1e-9))
        advance_steps = integrator.advance()
        patch = self.patch_slices

        def advance(values: jax.Array, failure: jax.Array, steps: jax.Array) -> Any:
            # F is an argument, not a closure constant: one compile for every costmap.
            new_values = advance_steps(values, failure, steps)
            return new_values, jnp.max(jnp.abs(new_values[patch] - values[patch]))

        self._advance = jax.jit(advance)
        self._advance_batch = jax.jit(jax.vmap(advance, in_axes=(0, 0, None)))

    @property
    def window(self) -> float:
        """The backward time between convergence checks (s): whole CFL steps."""
        return self.steps_per_window * self.time_step

    def failure_function(self, sdf: np.ndarray) -> np.ndarray:
        """F on the full grid: the SDF at the positional nodes, constant along other dims."""
        sdf = np.asarray(sdf, dtype=np.float32)
        if sdf.shape != self.grid.shape[:2]:
            raise ValueError(f"sdf has shape {sdf.shape}, the grid needs {self.grid.shape[:2]}")
        return np.broadcast_to(sdf.reshape(sdf.shape + (1,) * (self.grid.ndim - 2)), self.grid.shape).copy()

    def _windows(self) -> Iterator[int]:
        """Steps per window until the horizon cap (the last window may be shorter)."""
        done = 0
        while done < self.max_steps:
            steps = min(self.steps_per_window, self.max_steps - done)
            done += steps
            yield steps

    def solve(self, sdf: np.ndarray) -> SolveResult:
        """The converged value function for one costmap's SDF (H, W)."""
        start = time.perf_counter()
        failure = jnp.asarray(self.failure_function(sdf))
        values, steps_done, delta, converged = failure, 0, float("inf"), False
        for steps in self._windows():
            values, delta_array = self._advance(values, failure, jnp.int32(steps))
            steps_done += steps
            delta = float(delta_array)
            if delta < self.settings.tolerance:
                converged = True
                break
        value = np.asarray(values)
        return SolveResult(value, converged, -steps_done * self.time_step, delta, time.perf_counter() - start)

    def solve_batch(self, sdfs: np.ndarray) -> list[SolveResult]:
        """Several costmaps in one vmapped call; each keeps the value at its own convergence.

        Every costmap's result is the value at the first window where it converged, so
        it does not depend on which other costmaps share the batch beyond ~1e-7 float
        differences per window of the batched kernels.
        """
        sdfs = np.asarray(sdfs)
        if sdfs.ndim != 3:
            raise ValueError(f"sdfs must be (B, H, W), got shape {sdfs.shape}")
        start = time.perf_counter()
        failures = jnp.asarray(np.stack([self.failure_function(s) for s in sdfs]))
        values = failures
        batch = len(sdfs)
        done = np.zeros(batch, dtype=bool)
        results: list[Any] = [None] * batch
        steps_done = 0
        for steps in self._windows():
            values, deltas = self._advance_batch(values, failures, jnp.int32(steps))
            steps_done += steps
            deltas_np = np.asarray(deltas)
            last = steps_done >= self.max_steps
            record = ~done & ((deltas_np < self.settings.tolerance) | last)
            if record.any():
                host = np.asarray(values)
                for k in np.nonzero(record)[0]:
                    converged = bool(deltas_np[k] < self.settings.tolerance)
                    results[k] = (host[k].copy(), converged, -steps_done * self.time_step, float(deltas_np[k]))
                done |= record
            if done.all():
                break
        seconds = (time.perf_counter() - start) / batch
        return [SolveResult(v, c, ft, d, seconds) for v, c, ft, d in results]


@functools.lru_cache(maxsize=8)
def _cached_solver(dynamics: ControlAffineDynamics, grid_key: tuple, settings: SolverSettings) -> ReachabilitySolver:
    shape, resolution = grid_key
    return ReachabilitySolver(dynamics, StateGrid.for_costmap(dynamics, shape, resolution), settings)


def solver_for(
    dynamics: ControlAffineDynamics, shape: tuple[int, ...], resolution: float, settings: SolverSettings
) -> ReachabilitySolver:
    """The process-wide solver for this (dynamics, grid, settings): build once, reuse per costmap."""
    return _cached_solver(dynamics, (tuple(int(n) for n in shape), float(resolution)), settings)
