"""Batches from a dataset store: per-batch reads, a seeded order, a worker's share.

A run whose samples fit a memory budget holds them (`hold`, `orncbf.training.held_samples`);
otherwise nothing is held beyond the batches in flight, so a store larger than memory trains.
Every random draw is a pure function of (seed, epoch, step) and of a sample's
slot in the global batch, never of the worker count: worker r of W takes slots
r, r + W, ... of each global batch, so W workers see exactly the samples and points that
one process sees (see `loss_scale` for the gradient side).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from orncbf.store.plausibility import check_magnitudes, magnitude_bound
from orncbf.training.geometry import DatasetGeometry
from orncbf.training.held_samples import HeldSamples, held_bytes

if TYPE_CHECKING:
    from orncbf.store import DatasetReader

FIELDS = ("sdf", "value")  # what a batch reads of a sample

# Stream tags of the seeded generators (so that epochs, steps and purposes never share a stream).
ORDER, POINTS, OBSTACLES = 0, 1, 2


class BatchError(ValueError):
    """A split or batch that cannot be formed (e.g. no validation costmaps)."""


@dataclass(frozen=True)
class Batch:
    """One worker's share of a global batch."""

    positions: np.ndarray  # (b,) reader positions
    sdf: torch.Tensor  # (b, H, W) float32, metres
    states: torch.Tensor  # (b, N, n) float32
    value: torch.Tensor  # (b, N) float32, V at `states`
    global_points: int  # points in the whole global batch (all workers)


@dataclass(frozen=True)
class Step:
    """One global optimizer step: its index in the epoch and the whole global batch."""

    seed: int
    epoch: int
    index: int
    positions: np.ndarray  # reader positions of the whole global batch


def split_positions(reader: DatasetReader, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) reader positions, grouped by source costmap (`DatasetReader.split`)."""
    train, validation = reader.split(val_fraction, seed)
    costmaps = reader.layout.num_source_costmaps
    if len(validation) == 0 or len(train) == 0:
        raise BatchError(
            f"val_fraction = {val_fraction} of the store's {costmaps} source costmaps gives "
            f"{len(train)} training and {len(validation)} validation samples; both must be > 0 "
            f"(choose val_fraction so that round(val_fraction * {costmaps}) is between 1 and {costmaps - 1})"
        )
    return train, validation


def epoch_order(positions: np.ndarray, seed: int, epoch: int) -> np.ndarray:
    """The training positions of `epoch` in their shuffled order."""
    return np.random.default_rng([seed, ORDER, epoch]).permutation(positions)


def global_batches(order: np.ndarray, batch_size: int, world_size: int) -> list[np.ndarray]:
    """`order` in global batches of `batch_size`; a last batch with fewer samples than workers
    is dropped, because every worker must take part in every step."""
    batches = [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
    return [b for b in batches if len(b) >= world_size]


class BatchSource:
    """Reads batches of one store for one worker (rank of world_size)."""

    def __init__(
        self,
        reader: DatasetReader,
        geometry: DatasetGeometry,
        rank: int = 0,
        world_size: int = 1,
        points_per_sample: int | None = None,
    ) -> None:
        if not 0 <= rank < world_size:
            raise BatchError(f"rank = {rank} must be in [0, world_size = {world_size})")
        self.reader = reader
        self.magnitude_bound = magnitude_bound(reader.layout)
        self.rank, self.world_size = rank, world_size
        self.patch_states = torch.from_numpy(geometry.patch_states())  # (P, n)
        total = self.patch_states.shape[0]
        if points_per_sample is not None and not 1 <= points_per_sample:
            raise BatchError(f"points_per_sample = {points_per_sample} must be >= 1 (or None for all {total})")
        self.points_per_sample = None if points_per_sample is None or points_per_sample >= total else points_per_sample
        self.held: HeldSamples | None = None

    def hold(self, positions: np.ndarray, budget_bytes: float) -> bool:
        """Read the samples at `positions` into memory once, if they fit `budget_bytes`; every
        later read of them comes from memory. False (and nothing held) when they do not fit."""
        positions = np.unique(np.asarray(positions, dtype=np.int64))
        if held_bytes(self.reader, FIELDS, len(positions)) > budget_bytes:
            return False
        self.held = HeldSamples(positions, FIELDS, self._read_store)
        return True

    @property
    def patch_points(self) -> int:
        return int(self.patch_states.shape[0])

    def training_epoch(self, positions: np.ndarray, batch_size: int, seed: int, epoch: int) -> list[Step]:
        """This worker's steps of `epoch`: (global step, its slots of the global batch)."""
        steps = global_batches(epoch_order(positions, seed, epoch), batch_size, self.world_size)
        return [Step(seed, epoch, k, batch) for k, batch in enumerate(steps)]

    def load_training(self, step: Step) -> Batch:
        """Read this worker's share of a training step, with its random point subset."""
        mine = step.positions[self.rank :: self.world_size]
        arrays = self._read(mine)
        value = torch.from_numpy(arrays["value"]).reshape(len(mine), -1)  # (b, P)
        b, total = value.shape
        if self.points_per_sample is None:
            states = self.patch_states.expand(b, -1, -1)
            return Batch(mine, torch.from_numpy(arrays["sdf"]), states, value, len(step.positions) * total)
        generator = torch.Generator().manual_seed(_seed_of(step.seed, POINTS, step.epoch, step.index))
        # One subset per slot of the global batch, drawn for all slots, so that it does not depend on W.
        keys = torch.rand((len(step.positions), total), generator=generator)
        # The N smallest keys (a top-k, not a full argsort: ~0.3 of the draw's CPU at paper size); their order is
        # immaterial, every loss is a mean over the points.
        smallest = keys[self.rank :: self.world_size].topk(self.points_per_sample, dim=1, largest=False, sorted=False)
        index = smallest.indices  # (b, N)
        states = self.patch_states[index]  # (b, N, n)
        return Batch(
            mine,
            torch.from_numpy(arrays["sdf"]),
            states,
            value.gather(1, index),
            len(step.positions) * self.points_per_sample,
        )

    def validation(self, positions: np.ndarray, batch_size: int) -> Iterator[Batch]:
        """This worker's share of the validation positions, every patch point, in store order."""
        mine = np.sort(positions)[self.rank :: self.world_size]
        for start in range(0, len(mine), batch_size):
            chunk = mine[start : start + batch_size]
            arrays = self._read(chunk)
            value = torch.from_numpy(arrays["value"]).reshape(len(chunk), -1)
            states = self.patch_states.expand(len(chunk), -1, -1)
            yield Batch(chunk, torch.from_numpy(arrays["sdf"]), states, value, len(positions) * value.shape[1])

    def _read(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        if self.held is not None and np.isin(positions, self.held.positions).all():
            return self.held.read(positions)  # checked when it was filled
        return self._read_store(positions)

    def _read_store(self, positions: np.ndarray) -> dict[str, np.ndarray]:
        arrays = self.reader.read(positions, fields=FIELDS)
        for name in ("sdf", "value"):
            bad = ~np.isfinite(arrays[name].reshape(len(positions), -1)).all(axis=1)
            if bad.any():
                raise BatchError(
                    f"store {self.reader.uri!r}: samples at positions {positions[bad][:10].tolist()} have "
                    f"non-finite {name} values; regenerate them or exclude their shards"
                )
        check_magnitudes(arrays, self.magnitude_bound, self.reader.uri, positions)
        return arrays


def obstacle_generator(seed: int, positions: np.ndarray) -> torch.Generator:
    """The generator of the points drawn inside occupied cells for a validation batch."""
    return torch.Generator().manual_seed(_seed_of(seed, OBSTACLES, int(positions[0]), len(positions)))


def prefetch(loads: Iterator[Batch], depth: int = 2) -> Iterator[Batch]:
    """Run `loads` (store reads) on a thread, up to `depth` batches ahead of the consumer."""
    slots: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(item: tuple[str, Any]) -> bool:
        while not stop.is_set():
            try:
                slots.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        try:
            for batch in loads:
                if not put(("batch", batch)):
                    return
            put(("end", None))
        except BaseException as error:  # handed to the consumer, raised there
            put(("error", error))

    thread = threading.Thread(target=produce, name="orncbf-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            kind, item = slots.get()
            if kind == "error":
                raise item
            if kind == "end":
                return
            yield item
    finally:
        stop.set()
        thread.join()


def _seed_of(*parts: int) -> int:
    """A 63-bit torch seed from integers (numpy's SeedSequence mixes them)."""
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1, np.uint64)[0] >> np.uint64(1))
