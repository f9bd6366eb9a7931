"""ORN-CBF's guarantee (h < 0 inside observed obstacles) and that the model learns."""

import numpy as np
import pytest
import torch

from orncbf.dynamics import DubinsCar
from orncbf.fit_metrics import obstacle_metrics, occupied_cell_points
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.interpolation_torch import bilinear
from orncbf.losses import rwmse
from orncbf.model import CBFModel, HyperNetworkConfig, MainNetworkSpec, ModelConfig
from orncbf.sdf import signed_distance

RESOLUTION = 0.1
SHAPE = (12, 12)
GRID = StateGrid.for_costmap(DubinsCar(), (*SHAPE, 8), RESOLUTION)
ORIGIN = torch.tensor([-SHAPE[0] * RESOLUTION / 2, -SHAPE[1] * RESOLUTION / 2])
SMALL = HyperNetworkConfig(channels=(8, 16), pooled_size=2, latent_dim=32)


def random_costmaps(rng, batch, density):
    occupancy = rng.uniform(size=(batch, *SHAPE)) < density
    occupancy[0, 3:6, 2:9] = True  # a wall, so every batch has occupied cells
    sdf = torch.tensor(np.stack([signed_distance(o, RESOLUTION) for o in occupancy]))
    return torch.tensor(occupancy), sdf


def perturb(model, scale, generator):
    with torch.no_grad():
        for p in model.parameters():
            p.add_(scale * (p.std() + 0.1) * torch.randn(p.shape, generator=generator))


def occupied_states(occupied, per_observation, generator):
    points, valid = occupied_cell_points(occupied, ORIGIN, RESOLUTION, per_observation, generator)
    theta = (torch.rand(points.shape[:2], generator=generator, dtype=torch.float64) * 2 - 1) * torch.pi
    return torch.cat([points, theta[..., None]], dim=-1).float(), valid


def cell_corners(occupied):
    """Every corner of every occupied cell (the worst case of the SDF margin), per observation."""
    corners = []
    for grid in occupied:
        i, j = np.nonzero(grid.numpy())
        c = np.concatenate([np.stack([i + di, j + dj], -1) for di in (0, 1) for dj in (0, 1)])
        corners.append(c * RESOLUTION + ORIGIN.numpy())
    n = min(len(c) for c in corners)
    return torch.tensor(np.stack([c[:n] for c in corners]))


@pytest.mark.parametrize("scale", [0.0, 1.0, 10.0], ids=["init", "perturbed", "wild"])
def test_orn_is_negative_inside_every_observed_obstacle(scale):
    rng, generator = np.random.default_rng(0), torch.Generator().manual_seed(0)
    occupied, sdf = random_costmaps(rng, 4, density=0.25)
    sdf = sdf.float()
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", MainNetworkSpec.for_state_grid(GRID, patch=(8, 8)), SMALL))
    perturb(model, scale, generator)
    states, valid = occupied_states(occupied, 2000, generator)  # 8000 points
    with torch.no_grad():
        h = model(sdf, states, ORIGIN, RESOLUTION)
    assert valid.all() and obstacle_metrics(h, valid).occupied_nonnegative == 0
    assert float(h.max()) < 0
    corners = cell_corners(occupied).float()
    corner_states = torch.cat([corners, torch.zeros_like(corners[..., :1])], dim=-1)
    with torch.no_grad():
        assert float(model(sdf, corner_states, ORIGIN, RESOLUTION).max()) < 0


def test_on_variant_has_no_such_guarantee():
    """The ablation can call an obstacle safe: the check above is not vacuous."""
    rng, generator = np.random.default_rng(0), torch.Generator().manual_seed(0)
    occupied, sdf = random_costmaps(rng, 4, density=0.25)
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("on", MainNetworkSpec.for_state_grid(GRID, patch=(8, 8)), SMALL))
    perturb(model, 1.0, generator)
    states, valid = occupied_states(occupied, 2000, generator)
    with torch.no_grad():
        h = model(sdf.float(), states, ORIGIN, RESOLUTION)
    assert obstacle_metrics(h, valid).occupied_nonnegative > 0


@pytest.mark.parametrize("variant", ["orn", "on"])
def test_adam_reduces_rwmse_on_a_synthetic_value(variant):
    """Target V = d̂ − (0.3 + 0.2 cos θ): a residual that depends on the state."""
    rng = np.random.default_rng(1)
    _, sdf = random_costmaps(rng, 4, density=0.1)
    sdf = sdf.float()
    states = torch.tensor(GRID.states(central_patch_slices(GRID.shape, (8, 8))).reshape(1, -1, 3))
    states = states.float().expand(4, -1, -1)  # (4, 512, 3)
    target = bilinear(sdf, states[..., :2], ORIGIN, RESOLUTION) - (0.3 + 0.2 * torch.cos(states[..., 2]))
    torch.manual_seed(0)
    model = CBFModel(ModelConfig(variant, MainNetworkSpec.for_state_grid(GRID, patch=(8, 8)), SMALL))
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(60):
        loss = rwmse(model(sdf, states, ORIGIN, RESOLUTION), target)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert losses[-1] < 0.1 * losses[0], losses[::10]
