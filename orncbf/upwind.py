"""Upwind WENO3 derivatives along one axis of a grid array, written on whole arrays.

hj_reachability's `upwind_first.WENO3` with its boundary conditions, formula for
formula (third-order WENO, ε = 1e-6 on the smoothness indicators): over the four first
differences D0…D3 around a node (D1 ends at it, D2 starts there), the candidate slopes
a0 = (3 D1 − D0)/2, a1 = (D1 + D2)/2, a2 = (3 D2 − D3)/2 are blended as
left = (a0 w0 + a1 w1)/(w0 + w1) with w = (1/3, 2/3)/(S + ε)² and
right = (a1 w1 + a2 w2)/(w1 + w2) with w = (2/3, 1/3)/(S + ε)², S the squared second
differences D1 − D0, D2 − D1, D3 − D2.

hj applies the 1-D scheme through nested vmaps over the other axes and stacks the dims
into a trailing axis; here each axis is sliced directly and its left/right pair returned
on its own, so XLA sees a few fused elementwise loops per axis. With the integrator's
layout (`orncbf.hj_integrator`) a step on the paper grids takes 3.6× (Dubins) and 4.5×
(double integrator) less CPU than hj's derivatives did (docs/benchmarks.md).

Divisions. The blend is written without reciprocals: with q = (S + ε)², left =
(a0 q1 + 2 a1 q0)/(q1 + 2 q0) and right = (2 a1 q2 + a2 q1)/(2 q2 + q1), hj's weights
multiplied through by 3 q0 q1 (q1 q2). The first differences are left undivided (h D) and ε
scaled by h², so every q carries the same factor h⁴, which cancels, and the slope's 1/h joins
the blend's one division: the compiled Dubins step holds 12 divisions instead of 21 (a
reciprocal per node and axis, the differences' divisions by h), 1.3–1.4× less CPU per step
(docs/benchmarks.md). An earlier rewrite, a0 + (a1 − a0)·2q0/(2q0 + q1) beside the
reciprocals, made a whole step ~10× slower under XLA on CPU (XLA's fusion of the step, not the
arithmetic: one axis alone was not slower), so a new form is timed on the whole step.
The result equals hj's to float32 rounding (~1e-7 relative; tests compare them).

`weno3_upwind` is the one of the pair that a drift's sign picks, with one blend; `pad` also
takes fixed ghost offsets (`ghost_offsets`) for the integrator's positional boundaries.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp

WENO_EPS = 1e-6  # hj_reachability.finite_differences.upwind_first.WENO_EPS
PAD = 2  # WENO3 reads two nodes beyond each end

Array = Any


def _along(values: Array, axis: int, start: int, stop: int) -> Array:
    index = [slice(None)] * values.ndim
    index[axis] = slice(start, stop)
    return values[tuple(index)]


GhostOffsets = tuple[list[Any], list[Any]]  # (low side, high side), PAD each, ordered as the ghost nodes


def pad(values: Array, axis: int, periodic: bool, offsets: GhostOffsets | None = None) -> Array:
    """Two ghost nodes each side: wrapped (periodic); else the end's value plus the given
    `offsets` (each broadcast against an end slice); else hj's `extrapolate_away_from_zero`."""
    n = values.shape[axis]
    if periodic:
        return jnp.concatenate([_along(values, axis, n - PAD, n), values, _along(values, axis, 0, PAD)], axis=axis)
    first, second = _along(values, axis, 0, 1), _along(values, axis, 1, 2)
    last, before = _along(values, axis, n - 1, n), _along(values, axis, n - 2, n - 1)
    if offsets is not None:
        low_offsets, high_offsets = offsets
        return jnp.concatenate(
            [*(first + o for o in low_offsets), values, *(last + o for o in high_offsets)], axis=axis
        )
    # The ghost values move away from zero with the end's slope magnitude, as hj's do.
    low_slope = jnp.sign(first) * jnp.abs(second - first)
    high_slope = jnp.sign(last) * jnp.abs(last - before)
    lows = [first + low_slope * k for k in range(PAD, 0, -1)]
    highs = [last + high_slope * k for k in range(1, PAD + 1)]
    return jnp.concatenate([*lows, values, *highs], axis=axis)


def ghost_offsets(values: Array, axis: int) -> GhostOffsets:
    """How far hj's ghost nodes of `values` lie from its ends: `pad(x, axis, False,
    ghost_offsets(f, axis))` extends x beyond its ends as hj's extrapolation extends f."""
    n = values.shape[axis]
    padded = pad(values, axis, False)
    first, last = _along(values, axis, 0, 1), _along(values, axis, n - 1, n)
    lows = [_along(padded, axis, k, k + 1) - first for k in range(PAD)]
    highs = [_along(padded, axis, n + PAD + k, n + PAD + k + 1) - last for k in range(PAD)]
    return lows, highs


def _candidates(
    values: Array, axis: int, spacing: float, periodic: bool, offsets: GhostOffsets | None = None
) -> tuple[list[Array], list[Array]]:
    """h·a0, h·a1, h·a2 at each node and h⁴ (S + ε)² of their stencils (q0, q1, q2)."""
    n = values.shape[axis]
    padded = pad(values, axis, periodic, offsets)  # n + 4 along axis
    steps = _along(padded, axis, 1, n + 4) - _along(padded, axis, 0, n + 3)  # h D, n + 3
    curvature = _along(steps, axis, 1, n + 3) - _along(steps, axis, 0, n + 2)  # n + 2
    # h⁴ (S + ε)² = (h² S + h² ε)²: the common h⁴ cancels in every weight ratio.
    smoothness = jnp.square(jnp.square(curvature) + WENO_EPS * spacing * spacing)
    q = [_along(smoothness, axis, k, n + k) for k in range(3)]
    d0, d1, d2, d3 = (_along(steps, axis, k, n + k) for k in range(4))
    return [-0.5 * d0 + 1.5 * d1, 0.5 * d1 + 0.5 * d2, 1.5 * d2 - 0.5 * d3], q


def weno3(
    values: Array, axis: int, spacing: float, periodic: bool, offsets: GhostOffsets | None = None
) -> tuple[Array, Array]:
    """(left, right) derivative approximations along `axis`, each shaped like `values`."""
    (a0, a1, a2), (q0, q1, q2) = _candidates(values, axis, spacing, periodic, offsets)
    # hj's weights (1/3, 2/3)/(S + ε)² and (2/3, 1/3)/(S + ε)², multiplied through by 3 q q'
    left = (a0 * q1 + 2 * a1 * q0) / (spacing * (q1 + 2 * q0))
    right = (2 * a1 * q2 + a2 * q1) / (spacing * (2 * q2 + q1))
    return left, right


def weno3_upwind(
    values: Array, axis: int, spacing: float, periodic: bool, forward: Array, offsets: GhostOffsets | None = None
) -> Array:
    """The one derivative the flow picks: `right` of `weno3` where `forward` (boolean, broadcast
    against `values`), else `left`; the same formulas, with one blend instead of two."""
    (a0, a1, a2), (q0, q1, q2) = _candidates(values, axis, spacing, periodic, offsets)
    outer_smoothness = jnp.where(forward, q2, q0)
    outer = jnp.where(forward, a2, a0)
    return (outer * q1 + 2 * a1 * outer_smoothness) / (spacing * (q1 + 2 * outer_smoothness))
