"""The safety margin δ: h − δ with a certified false-safe rate at the patch nodes.

For held-out samples, h is evaluated at every patch node; over the n nodes with V ≤ 0
(truly unsafe, `orncbf.fit_metrics`), k(δ) = #(h − δ > 0) counts those that h − δ calls safe.
δ is the smallest value ≥ 0 at which the one-sided Clopper-Pearson upper bound on the
false-safe rate k/n, at `confidence`, is ≤ `epsilon`. The bound grows with k and k(δ)
falls as δ grows, so δ is read off h sorted over the unsafe nodes: with k* the largest
count whose bound is ≤ ε, δ = max(0, the (k* + 1)-th largest h) (no grid search).

The bound is per node. The nodes of one costmap (and its augmented copies) are strongly
correlated, so the honest sample size lies between the number of costmaps, which is
recorded next to n, and n: read the bound as a statement about patch nodes drawn like
these, not as one about independent observations. With k = 0 the bound is
1 − (1 − c)^(1/n), so ε is reachable only with n ≥ ln(1 − c) / ln(1 − ε) unsafe nodes
(299 for ε = 1 %, c = 95 %).

Subtracting δ ≥ 0 keeps the ORN guarantee: h − δ ≤ h ≤ d̂, so h − δ < 0 wherever d̂ < 0.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

from orncbf.checkpoints.format import WEIGHTS, CheckpointError
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.manifest import CheckpointManifest
from orncbf.checkpoints.margin import MarginSamples, SafetyMargin, Split
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.write import update_manifest
from orncbf.model import CBFModel
from orncbf.training.batches import BatchSource, prefetch
from orncbf.training.geometry import DatasetGeometry

if TYPE_CHECKING:
    from orncbf.store import DatasetReader

BATCH_SIZE = 16  # samples per forward pass


class CalibrationError(ValueError):
    """A margin that cannot be certified as asked (too few unsafe nodes, bad ε or confidence)."""


@dataclass(frozen=True)
class MarginFit:
    """δ and its count: k = false_safe of n = nodes, with the bound at δ; `certified` is the
    smallest δ the bound allows (δ itself unless a floor raised it)."""

    delta: float
    false_safe: int
    nodes: int
    upper_bound: float
    certified: float


def clopper_pearson_upper(false_safe: int, nodes: int, confidence: float) -> float:
    """The one-sided Clopper-Pearson upper bound on a rate with k = `false_safe` of n = `nodes`:
    the `confidence` quantile of Beta(k + 1, n − k); 1 when k = n."""
    from scipy.stats import beta

    if not 0 <= false_safe <= nodes or nodes < 1:
        raise CalibrationError(f"false_safe = {false_safe} must be in [0, nodes = {nodes}] with nodes >= 1")
    if false_safe == nodes:
        return 1.0
    return float(beta.ppf(confidence, false_safe + 1, nodes - false_safe))


def fit_margin(h_unsafe: np.ndarray, epsilon: float, confidence: float, min_delta: float = 0.0) -> MarginFit:
    """The smallest δ ≥ 0 whose bound is ≤ `epsilon`, from h at the nodes with V ≤ 0 (any shape),
    raised to `min_delta` where it is smaller (a larger δ only lowers the count and the bound)."""
    _check_levels(epsilon, confidence)
    if not (math.isfinite(min_delta) and min_delta >= 0):
        raise CalibrationError(f"min_delta = {min_delta!r} must be a finite number >= 0 (metres)")
    h = np.asarray(h_unsafe, dtype=np.float64).ravel()
    n = h.size
    if n == 0:
        raise CalibrationError("the calibration samples hold no patch node with V <= 0; nothing to calibrate on")
    if not np.isfinite(h).all():
        raise CalibrationError(f"h is not finite at {int((~np.isfinite(h)).sum())} of {n} unsafe nodes")
    least = clopper_pearson_upper(0, n, confidence)
    if least > epsilon:
        needed = math.ceil(math.log(1 - confidence) / math.log(1 - epsilon))
        raise CalibrationError(
            f"epsilon = {epsilon} cannot be certified at confidence {confidence} from n = {n} patch nodes with "
            f"V <= 0: even k = 0 gives the bound 1 - (1 - {confidence})^(1/{n}) = {least:.4g}; it needs n >= "
            f"{needed} (more held-out costmaps, --split all) or a larger epsilon"
        )
    allowed = _largest_allowed_count(n, epsilon, confidence)
    descending = np.sort(h)[::-1]
    # #(h > δ) <= allowed exactly when δ >= the (allowed + 1)-th largest h; below it the count exceeds it.
    certified = max(0.0, float(descending[allowed]))
    delta = max(certified, float(min_delta))
    false_safe = int(np.count_nonzero(h - delta > 0))
    return MarginFit(delta, false_safe, n, clopper_pearson_upper(false_safe, n, confidence), certified)


def _largest_allowed_count(n: int, epsilon: float, confidence: float) -> int:
    """The largest k with bound(k, n) <= ε (bisection: the bound increases with k; bound(0) <= ε)."""
    low, high = 0, n  # bound(low) <= ε; bound(n) = 1 > ε
    while high - low > 1:
        middle = (low + high) // 2
        if clopper_pearson_upper(middle, n, confidence) <= epsilon:
            low = middle
        else:
            high = middle
    return low


@torch.no_grad()
def unsafe_node_values(
    model: CBFModel,
    reader: DatasetReader,
    positions: np.ndarray,
    geometry: DatasetGeometry,
    device: torch.device | None = None,
    batch_size: int = BATCH_SIZE,
) -> np.ndarray:
    """h (float64) at every patch node with V ≤ 0 of the samples at reader `positions`."""
    model.eval()
    device = device or next(model.parameters()).device
    origin = torch.tensor(geometry.origin, device=device)
    found = []
    for batch in prefetch(BatchSource(reader, geometry).validation(positions, batch_size)):
        sdf, states, value = (t.to(device) for t in (batch.sdf, batch.states, batch.value))
        h = model(sdf, states, origin, geometry.resolution)  # (b, P)
        found.append(h[value <= 0].double().cpu().numpy())
    return np.concatenate(found) if found else np.zeros(0)


def calibrate(
    model: CBFModel,
    reader: DatasetReader,
    positions: np.ndarray,
    split: Split,
    epsilon: float,
    confidence: float,
    device: torch.device | None = None,
    allow_dynamics_import: bool = False,
    min_delta: float = 0.0,
) -> SafetyMargin:
    """The margin of `model` on the samples at reader `positions` (`split` says which they are),
    at least `min_delta`; `allow_dynamics_import` is the trainer's gate on a store naming its
    dynamics by import path."""
    _check_levels(epsilon, confidence)
    positions = np.asarray(positions)
    if len(positions) == 0:
        raise CalibrationError(f"the {split!r} split of {reader.uri!r} holds no samples")
    geometry = DatasetGeometry.from_reader(reader, allow_dynamics_import)
    fit = fit_margin(unsafe_node_values(model, reader, positions, geometry, device), epsilon, confidence, min_delta)
    costmaps = len(np.unique(reader.source_indices()[positions]))
    return SafetyMargin(
        delta=fit.delta,
        epsilon=epsilon,
        confidence=confidence,
        nodes=fit.nodes,
        false_safe=fit.false_safe,
        upper_bound=fit.upper_bound,
        costmaps=costmaps,
        min_delta=float(min_delta),
        certified_delta=fit.certified,
        samples=MarginSamples(
            store=reader.uri, spec_hash=reader.attributes.get("spec_hash"), split=split, observations=len(positions)
        ),
    )


def calibrate_checkpoint(
    path: str | os.PathLike[str],
    reader: DatasetReader,
    split: Split = "val",
    epsilon: float = 0.01,
    confidence: float = 0.95,
    device: torch.device | None = None,
    allow_dynamics_import: bool = False,
    min_delta: float = 0.0,
) -> tuple[Path, SafetyMargin]:
    """Calibrate the checkpoint at `path` on `reader` and write the margin into its manifest
    (atomically; the other files are kept). `val` takes the checkpoint's own validation
    costmaps and needs the store it was trained on; `all` takes every sample of `reader`."""
    checkpoint = load_checkpoint(path, device or "cpu")
    positions = calibration_positions(checkpoint.manifest, reader, split, allow_dynamics_import)
    margin = calibrate(
        checkpoint.model, reader, positions, split, epsilon, confidence, device, allow_dynamics_import, min_delta
    )
    return update_manifest(path, margin=margin), margin


def calibrate_run(
    directories: Sequence[Path],
    reader: DatasetReader,
    epsilon: float,
    confidence: float,
    device: torch.device | None = None,
    allow_dynamics_import: bool = False,
    min_delta: float = 0.0,
) -> SafetyMargin | None:
    """Calibrate each checkpoint of a finished run (`best/`, `last/`) on its validation split, δ at
    least `min_delta`; checkpoints with the same weights share one pass. The margin of the first one found."""
    margins: dict[str, SafetyMargin] = {}
    first = None
    for directory in directories:
        try:
            _, manifest, _ = read_manifest(directory)
        except CheckpointError:
            continue  # not written (e.g. no finite validation loss gave a best/)
        weights = manifest.files[WEIGHTS].sha256
        if weights in margins:
            update_manifest(directory, margin=margins[weights])
        else:
            margins[weights] = calibrate_checkpoint(
                directory, reader, "val", epsilon, confidence, device, allow_dynamics_import, min_delta
            )[1]
        first = first or margins[weights]
    return first


def calibration_positions(
    manifest: CheckpointManifest, reader: DatasetReader, split: Split, allow_dynamics_import: bool = False
) -> np.ndarray:
    """Reader positions of `split`, after checking that the store fits the checkpoint."""
    store = DatasetGeometry.from_reader(reader, allow_dynamics_import).record()
    recorded = manifest.geometry
    frame = ("shape", "resolution", "origin")  # the convention's wording may differ between versions
    fits = {
        "dynamics": (recorded.dynamics.to_dict(), store.dynamics.to_dict()),
        "grid": (recorded.grid.to_dict(), store.grid.to_dict()),
        "observation": tuple(
            {k: v for k, v in observation.to_dict().items() if k in frame}
            for observation in (recorded.observation, store.observation)
        ),
    }
    for key, (value, expected) in fits.items():
        if value != expected:
            raise CalibrationError(
                f"store {reader.uri!r} does not fit the checkpoint: its {key} is {expected!r:.200}, "
                f"the checkpoint's is {value!r:.200}"
            )
    if split == "all":
        return np.flatnonzero(reader.source_indices() >= 0)
    if split != "val":
        raise CalibrationError(f"split = {split!r} must be 'val' or 'all'")
    dataset = manifest.dataset
    stored_hash, store_hash = None if dataset is None else dataset.spec_hash, reader.attributes.get("spec_hash")
    division = None if dataset is None else dataset.split
    if stored_hash is None or division is None:
        raise CalibrationError("the checkpoint records no training split (dataset.split); use split 'all'")
    if stored_hash != store_hash:
        raise CalibrationError(
            f"split 'val' needs the store the checkpoint was trained on (spec {stored_hash}); {reader.uri!r} "
            f"holds spec {store_hash}: give that store, or use split 'all' for a store held out entirely"
        )
    return reader.split(division.val_fraction, division.seed)[1]


def _check_levels(epsilon: float, confidence: float) -> None:
    for name, level in (("epsilon", epsilon), ("confidence", confidence)):
        if not 0 < level < 1:  # NaN fails too
            raise CalibrationError(f"{name} = {level!r} must be a number strictly between 0 and 1")
