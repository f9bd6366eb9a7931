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
(double integrator) less CPU than hj's derivatives did (docs/benchmarks.md). Keep the
reciprocal 1/(S + ε)² below: the algebraically equal form left = a0 + (a1 − a0)·2q0/(2q0 + q1)
with q = (S + ε)² made a whole step ~10× slower under XLA on CPU (measured; on one axis alone it
was not slower, so it is XLA's fusion of the step, not the arithmetic).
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
    """The slopes a0, a1, a2 at each node and the inverse smoothness r0, r1, r2 of their stencils."""
    n = values.shape[axis]
    padded = pad(values, axis, periodic, offsets)  # n + 4 along axis
    slopes = (_along(padded, axis, 1, n + 4) - _along(padded, axis, 0, n + 3)) / spacing  # D, n + 3
    curvature = _along(slopes, axis, 1, n + 3) - _along(slopes, axis, 0, n + 2)  # n + 2
    # 1/(S + ε)² once per node, shared by the left and right weights of its neighbours.
    inverse_smoothness = 1.0 / jnp.square(jnp.square(curvature) + WENO_EPS)
    r = [_along(inverse_smoothness, axis, k, n + k) for k in range(3)]
    d0, d1, d2, d3 = (_along(slopes, axis, k, n + k) for k in range(4))
    return [-0.5 * d0 + 1.5 * d1, 0.5 * d1 + 0.5 * d2, 1.5 * d2 - 0.5 * d3], r


def weno3(
    values: Array, axis: int, spacing: float, periodic: bool, offsets: GhostOffsets | None = None
) -> tuple[Array, Array]:
    """(left, right) derivative approximations along `axis`, each shaped like `values`."""
    (a0, a1, a2), (r0, r1, r2) = _candidates(values, axis, spacing, periodic, offsets)
    w0, w1 = r0 / 3, 2 * r1 / 3
    left = (w0 * a0 + w1 * a1) / (w0 + w1)
    v1, v2 = 2 * r1 / 3, r2 / 3
    right = (v1 * a1 + v2 * a2) / (v1 + v2)
    return left, right


def weno3_upwind(
    values: Array, axis: int, spacing: float, periodic: bool, forward: Array, offsets: GhostOffsets | None = None
) -> Array:
    """The one derivative the flow picks: `right` of `weno3` where `forward` (boolean, broadcast
    against `values`), else `left`; the same formulas, with one blend instead of two."""
    (a0, a1, a2), (r0, r1, r2) = _candidates(values, axis, spacing, periodic, offsets)
    outer_weight = jnp.where(forward, r2, r0) / 3
    inner_weight = 2 * r1 / 3
    return (outer_weight * jnp.where(forward, a2, a0) + inner_weight * a1) / (outer_weight + inner_weight)
