"""The training fields of a run's samples, read once and held in memory when they fit.

A random batch of 16 samples costs zarr one chunk request per sample and field: ~50 ms of CPU
per batch on this project's 2-core machine, as much as the step's own forward and backward on
the quickstart's 30×30 grid, and on the core that the step's second thread wants. Read in store
order, the same samples cost ~0.3 ms each. So a run whose samples fit the budget reads them once,
in store-ordered slices (checked as every per-batch read is), and serves batches from memory;
the batches are the same arrays bit for bit. A store larger than the budget is read per batch
as before, so a store larger than memory still trains.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from orncbf.store import DatasetReader

GIB = 2**30
SLICE = 1024  # samples per store-ordered read while filling


def held_bytes(reader: DatasetReader, fields: Sequence[str], samples: int) -> int:
    """Bytes that `samples` samples of `fields` take in memory."""
    per_sample = sum(f.sample_bytes for f in reader.layout.fields if f.name in fields)
    return per_sample * samples


class HeldSamples:
    """`fields` of the reader positions `positions`, read through `read` (which checks them)."""

    def __init__(
        self,
        positions: np.ndarray,
        fields: Sequence[str],
        read: Callable[[np.ndarray], dict[str, np.ndarray]],
    ) -> None:
        self.positions = np.unique(np.asarray(positions, dtype=np.int64))
        self.fields = tuple(fields)
        parts = [read(self.positions[i : i + SLICE]) for i in range(0, len(self.positions), SLICE)]
        self.arrays = {name: np.concatenate([p[name] for p in parts]) for name in self.fields}

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.arrays.values())

    def read(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        """The held fields at reader `positions`, in that order (copies, as a store read gives)."""
        rows = np.searchsorted(self.positions, positions)
        if np.any(rows >= len(self.positions)) or np.any(
            self.positions[np.minimum(rows, len(self.positions) - 1)] != positions
        ):
            missing = np.setdiff1d(positions, self.positions)[:10].tolist()
            raise KeyError(f"positions {missing} are not held in memory")
        return {name: values[rows] for name, values in self.arrays.items()}
