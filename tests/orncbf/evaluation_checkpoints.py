"""Small untrained checkpoints for the evaluation tests (`orncbf.checkpoints.untrained`): real manifests,
random weights."""

from __future__ import annotations

from pathlib import Path

from orncbf.model import HyperNetworkConfig
from tests.orncbf.untrained_checkpoints import untrained_geometry, write_untrained_checkpoint

SMALL_HYPER = HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=16)


def small_checkpoint(
    directory: str | Path,
    dynamics: str,
    variant: str,
    cells: int = 24,
    resolution: float = 0.25,
    seed: int = 0,
) -> Path:
    """An untrained `variant` model over `cells`² observations at `resolution` m/cell."""
    geometry = untrained_geometry(dynamics, costmap_shape=(cells, cells), resolution=resolution, patch=(8, 8))
    return write_untrained_checkpoint(
        directory,
        variant=variant,  # type: ignore[arg-type]
        geometry=geometry,
        hidden=(16, 16, 8),
        hyper=SMALL_HYPER,
        seed=seed,
    )
