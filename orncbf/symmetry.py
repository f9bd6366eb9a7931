"""The 8 symmetries of the square (dihedral group D4) acting on costmaps, states and values.

Encoding. Element k ∈ 0..7 acts on a point p of the robot-centred plane as

    matrix(k) = R^(k % 4) @ M^(k // 4),   R = [[0, −1], [1, 0]],  M = [[−1, 0], [0, 1]],

i.e. the mirror x → −x is applied first (when k ≥ 4), then k % 4 quarter turns
counter-clockwise. `compose(a, b)` is "b first, then a": matrix(compose(a, b)) =
matrix(a) @ matrix(b).

A costmap transformed by g has the value function V'(g·x) = V(x) (the dynamics are
equivariant: g maps trajectories to trajectories and obstacles to obstacles). Where
the state grid maps onto itself under g, V' is an exact index permutation of V, so
augmenting a dataset by all 8 elements needs only one solve per coset of the exact
subgroup (`augmentation_plan`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from orncbf.dynamics import ControlAffineDynamics, SymmetryRole
from orncbf.grid import GridError, StateGrid, central_patch_slices

ELEMENTS: tuple[int, ...] = tuple(range(8))
NAMES: tuple[str, ...] = (
    "identity",
    "rot90",  # (x, y) → (−y, x)
    "rot180",  # (x, y) → (−x, −y)
    "rot270",  # (x, y) → (y, −x)
    "flip_x",  # (x, y) → (−x, y)
    "flip_antidiagonal",  # (x, y) → (−y, −x)
    "flip_y",  # (x, y) → (x, −y)
    "flip_diagonal",  # (x, y) → (y, x)
)
_QUARTER_TURN = np.array([[0, -1], [1, 0]], dtype=np.int64)
_MIRROR_X = np.array([[-1, 0], [0, 1]], dtype=np.int64)
# Components of the planar vectors that the roles name; headings are angles.
_VECTOR_ROLES: dict[str, tuple[str, str]] = {"x": ("x", "y"), "y": ("x", "y"), "vx": ("vx", "vy"), "vy": ("vx", "vy")}


class SymmetryError(ValueError):
    """An element, array or dynamics that a symmetry transform cannot act on."""


def _check(k: int) -> tuple[int, int]:
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 0 <= k < 8:
        raise SymmetryError(f"symmetry element k = {k!r} must be an int in 0..7 ({', '.join(NAMES)})")
    return int(k) % 4, int(k) // 4


def name(k: int) -> str:
    _check(k)
    return NAMES[k]


def matrix(k: int) -> np.ndarray:
    """The 2×2 integer matrix of element k acting on points (x, y)."""
    turns, mirrored = _check(k)
    return np.linalg.matrix_power(_QUARTER_TURN, turns) @ np.linalg.matrix_power(_MIRROR_X, mirrored)


def compose(a: int, b: int) -> int:
    """The element "b, then a". Uses M R^t = R^(−t) M to bring it back to R^t M^m."""
    (ta, ma), (tb, mb) = _check(a), _check(b)
    turns = (ta + (-tb if ma else tb)) % 4
    return turns + 4 * ((ma + mb) % 2)


def inverse(k: int) -> int:
    turns, mirrored = _check(k)
    return int(k) if mirrored else (-turns) % 4  # mirrors are involutions


def _wrap_angle(theta: np.ndarray) -> np.ndarray:
    return (theta + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class _DimAction:
    """Transformed state dim = sign · x[source] + offset (offset ≠ 0 only for headings)."""

    source: int
    sign: int
    offset: float


def _dim_actions(roles: tuple[SymmetryRole | None, ...], k: int) -> tuple[_DimAction, ...]:
    turns, mirrored = _check(k)
    if k == 0:
        return tuple(_DimAction(i, 1, 0.0) for i in range(len(roles)))
    if None in roles:
        raise SymmetryError(
            f"state roles {roles} include None: only the identity acts on such a state, got k = {k} ({NAMES[k]})"
        )
    if len(set(roles)) != len(roles):
        raise SymmetryError(f"state roles {roles} repeat a role: each of x, y, vx, vy, heading may appear once")
    a = matrix(k)
    actions = []
    for i, role in enumerate(roles):
        if role == "heading":
            # The heading vector (cos θ, sin θ): x → −x sends θ to π − θ, a quarter turn adds π/2.
            actions.append(_DimAction(i, -1 if mirrored else 1, np.pi * mirrored + np.pi / 2 * turns))
            continue
        assert role is not None
        pair = _VECTOR_ROLES[role]
        row = a[pair.index(role)]
        component = int(np.flatnonzero(row)[0])
        if pair[component] not in roles:
            raise SymmetryError(f"state roles {roles} have {role!r} without {pair[component]!r}")
        actions.append(_DimAction(roles.index(pair[component]), int(row[component]), 0.0))
    return tuple(actions)


def transform_states(dynamics: ControlAffineDynamics, states: np.ndarray, k: int) -> np.ndarray:
    """g·x for states (..., n): positions and velocities as vectors, headings wrapped to [−π, π)."""
    states = np.asarray(states)
    if states.shape[-1:] != (dynamics.state_dim,):
        raise SymmetryError(f"states.shape {states.shape} must end with {dynamics.name}'s {dynamics.state_dim} states")
    out = np.empty_like(states)
    roles = dynamics.symmetry_roles
    for i, action in enumerate(_dim_actions(roles, k)):
        out[..., i] = action.sign * states[..., action.source] + action.offset
        if roles[i] == "heading" and k != 0:
            out[..., i] = _wrap_angle(out[..., i])
    return out


def _signed_permutation_axes(k: int, shape: tuple[int, ...]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Axis order and flipped axes that move the cell at centred index c to matrix(k) @ c."""
    a = matrix(k)
    # out[q] = in[p] with p = aᵀ q: output axis i reads input axis j where a[i, j] ≠ 0,
    # reversed when a[i, j] = −1 (negating a centred index reverses the axis).
    sources = tuple(int(np.flatnonzero(a[i])[0]) for i in range(2))
    if sources != (0, 1) and shape[0] != shape[1]:
        raise SymmetryError(
            f"array.shape {shape} must have a square positional part for k = {k} ({NAMES[k]}), which swaps x and y"
        )
    flipped = tuple(i for i in range(2) if a[i, sources[i]] < 0)
    return sources, flipped


def transform_costmap(costmap: np.ndarray, k: int) -> np.ndarray:
    """The costmap (occupancy or SDF, leading axes [ix, iy], robot-centred) seen after g.

    The cell whose centre is p moves to the cell whose centre is matrix(k) @ p; trailing
    axes (if any) are carried along unchanged.
    """
    costmap = np.asarray(costmap)
    _check(k)
    if costmap.ndim < 2:
        raise SymmetryError(f"costmap.shape {costmap.shape} must have two leading positional axes [ix, iy]")
    sources, flipped = _signed_permutation_axes(k, costmap.shape)
    moved = np.transpose(costmap, (*sources, *range(2, costmap.ndim)))
    return np.ascontiguousarray(np.flip(moved, axis=flipped) if flipped else moved)


def _node_indices(nodes: np.ndarray, targets: np.ndarray, period: float | None) -> np.ndarray | None:
    """Index of the node equal to each target, or None unless that is a permutation of the nodes."""
    if len(targets) != len(nodes):
        return None
    difference = targets[:, None] - nodes[None, :]
    if period is not None:
        difference = (difference + period / 2) % period - period / 2
    indices = np.argmin(np.abs(difference), axis=1)
    tolerance = 1e-6 * (abs(float(nodes[1] - nodes[0])) if len(nodes) > 1 else 1.0)
    exact = np.abs(difference[np.arange(len(targets)), indices]) <= tolerance
    if not exact.all() or not np.array_equal(np.sort(indices), np.arange(len(nodes))):
        return None
    return indices


def _value_permutation(
    dynamics: ControlAffineDynamics, coordinates: tuple[np.ndarray, ...], k: int
) -> tuple[tuple[np.ndarray, ...], tuple[int, ...]] | None:
    """Per-axis index maps and the axis order with V'[q] = V[p], x(p) = g⁻¹·x(q); None if not exact."""
    try:
        actions = _dim_actions(dynamics.symmetry_roles, inverse(k))
    except SymmetryError:
        return None
    index_maps = []
    for j, action in enumerate(actions):
        dim = dynamics.states[j]
        period = None
        if dim.periodic and dim.upper is not None and dim.lower is not None:
            period = dim.upper - dim.lower
        targets = action.sign * coordinates[action.source] + action.offset
        indices = _node_indices(coordinates[j], targets, period)
        if indices is None:
            return None
        index_maps.append(indices)
    axes = tuple(next(j for j, a in enumerate(actions) if a.source == i) for i in range(len(actions)))
    return tuple(index_maps), axes


def is_exact(dynamics: ControlAffineDynamics, grid: StateGrid, k: int) -> bool:
    """Whether g maps the grid's nodes onto its nodes, so `transform_values` is an exact permutation.

    Decided by matching node coordinates, so it holds for any grid. For the built-in robots:
    double integrator, velocity nodes symmetric about 0 and equal for vx and vy: all 8.
    Dubins with n θ nodes from −π: rot180, flip_x, flip_y when n is even (θ + π, π − θ and
    −θ map nodes to nodes); the quarter turns and diagonal flips (±π/2 offsets) only when
    4 | n; for odd n still flip_y, because θ → −θ fixes the node at −π ≡ π.
    Any state without a symmetry role: the identity only.
    """
    _check(k)
    return _value_permutation(dynamics, grid.coordinates, k) is not None


def transform_values(dynamics: ControlAffineDynamics, grid: StateGrid, values: np.ndarray, k: int) -> np.ndarray:
    """V' with V'(g·x) = V(x) at every node: the value function of the costmap transformed by g.

    `values` is either the full grid (grid.shape) or a centred positional patch of it
    (p×p nodes, the other dims whole), which g maps onto itself.
    """
    values = np.asarray(values)
    _check(k)
    if values.ndim != grid.ndim or values.shape[2:] != grid.shape[2:]:
        raise SymmetryError(
            f"values.shape {values.shape} must be the grid's {grid.shape} or a central patch (p, p, *{grid.shape[2:]})"
        )
    try:
        patch = central_patch_slices(grid.shape, (values.shape[0], values.shape[1]))
    except GridError as error:
        raise SymmetryError(
            f"values.shape {values.shape} is not a centred patch of grid {grid.shape}: {error}"
        ) from None
    coordinates = tuple(c[s] for c, s in zip(grid.coordinates, patch, strict=True))
    permutation = _value_permutation(dynamics, coordinates, k)
    if permutation is None:
        raise SymmetryError(
            f"k = {k} ({NAMES[k]}) does not map grid {grid.shape} of {dynamics.name} onto itself; "
            f"exact elements: {[e for e in ELEMENTS if is_exact(dynamics, grid, e)]} (solve the transformed costmap)"
        )
    index_maps, axes = permutation
    return np.transpose(values[np.ix_(*index_maps)], axes)


class AugmentationStep(NamedTuple):
    """How to get the value of the costmap transformed by `element`:
    transform_values(value of `solve_element`'s costmap, derive_with)."""

    element: int
    solve_element: int  # the costmap transform_costmap(c, solve_element) is solved
    derive_with: int  # identity when element is itself solved

    @property
    def solved(self) -> bool:
        return self.element == self.solve_element


def augmentation_plan(dynamics: ControlAffineDynamics, grid: StateGrid) -> list[AugmentationStep]:
    """One solve per right coset of the exact subgroup H; every other element is derived.

    The costmap of g is (g s⁻¹)·(costmap of s), so a solved s yields g exactly when
    g s⁻¹ ∈ H. Solves = 8 / |H|: Dubins with 30 θ nodes 2, with 32 nodes 1; double integrator 1.
    """
    exact = {k for k in ELEMENTS if is_exact(dynamics, grid, k)}
    solved: list[int] = []
    plan = []
    for element in ELEMENTS:
        source = next((s for s in solved if compose(element, inverse(s)) in exact), None)
        if source is None:
            solved.append(element)
            plan.append(AugmentationStep(element, element, 0))
        else:
            plan.append(AugmentationStep(element, source, compose(element, inverse(source))))
    return plan
