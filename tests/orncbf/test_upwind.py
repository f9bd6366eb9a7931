"""`orncbf.upwind.weno3` is hj_reachability's WENO3 with its boundary conditions, axis by axis; the
one-sided form and the ghost-node offsets behind `SolverSettings.position_boundary`."""

import jax.numpy as jnp
import numpy as np
import pytest
from hj_reachability.finite_differences import upwind_first

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.grid import StateGrid
from orncbf.upwind import ghost_offsets, pad, weno3, weno3_upwind


@pytest.mark.parametrize(
    ("dynamics", "shape", "resolution"),
    [(DubinsCar(), (9, 7, 12), 0.25), (DoubleIntegrator2D(), (6, 8, 5, 7), 0.4)],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_weno3_equals_hj_on_every_axis(dynamics, shape, resolution, seed):
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    rng = np.random.default_rng(seed)
    # Smooth and rough parts, values of both signs at the ends (the ghost nodes move away from zero).
    states = grid.states()
    values = np.sin(states @ rng.normal(size=grid.ndim)) + 0.3 * rng.normal(size=shape)
    values = jnp.asarray(values, dtype=jnp.float32)
    hj_left, hj_right = grid.to_hj().upwind_grad_values(upwind_first.WENO3, values)
    for axis in range(grid.ndim):
        left, right = weno3(values, axis, grid.spacings[axis], axis in grid.periodic_dims)
        assert left.shape == right.shape == values.shape
        scale = float(jnp.abs(hj_left[..., axis]).max())
        np.testing.assert_allclose(np.asarray(left), np.asarray(hj_left[..., axis]), atol=2e-6 * scale)
        np.testing.assert_allclose(np.asarray(right), np.asarray(hj_right[..., axis]), atol=2e-6 * scale)


@pytest.mark.parametrize("periodic", [False, True])
def test_the_one_sided_derivative_is_the_side_the_drift_points_to(periodic):
    rng = np.random.default_rng(3)
    values = jnp.asarray(np.sin(np.linspace(0, 7, 11))[None, :, None] + 0.3 * rng.normal(size=(5, 11, 6)), jnp.float32)
    forward = jnp.asarray(rng.uniform(size=(5, 1, 6)) < 0.5)  # varies along the other axes only, as a drift sign does
    left, right = weno3(values, 1, 0.3, periodic)
    upwind = weno3_upwind(values, 1, 0.3, periodic, forward)
    scale = float(jnp.abs(left).max())
    np.testing.assert_allclose(np.asarray(upwind), np.asarray(jnp.where(forward, right, left)), atol=1e-6 * scale)
    assert bool(jnp.any(forward)) and not bool(jnp.all(forward))


def test_ghost_offsets_carry_one_array_s_extrapolation_to_another():
    rng = np.random.default_rng(4)
    failure = jnp.asarray(rng.normal(size=(7, 9)), jnp.float32)  # both signs at the ends
    values = failure - 0.25
    for axis in (0, 1):
        # offsets of an array itself rebuild hj's extrapolation of it
        np.testing.assert_allclose(pad(failure, axis, False, ghost_offsets(failure, axis)), pad(failure, axis, False))
        # another array gets the same steps beyond its ends: V − F stays constant outwards
        shifted = pad(values, axis, False, ghost_offsets(failure, axis))
        np.testing.assert_allclose(shifted - pad(failure, axis, False), -0.25, atol=1e-6)
        # zero offsets repeat the end values
        constant = np.moveaxis(np.asarray(pad(values, axis, False, ([0.0, 0.0], [0.0, 0.0]))), axis, 0)
        ends = np.moveaxis(np.asarray(values), axis, 0)
        np.testing.assert_array_equal(constant[:2], np.stack([ends[0]] * 2))
        np.testing.assert_array_equal(constant[-2:], np.stack([ends[-1]] * 2))
