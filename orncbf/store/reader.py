"""Reading a dataset store for training: samples by index, never whole arrays.

Reader positions 0 … len − 1 run over the samples of completed shards (in store order);
`sample_indices[i]` is where position i lives in the store's arrays. A shard whose
completion record is missing is invisible unless `include_incomplete=True`.
"""

from __future__ import annotations

import asyncio
import os
from collections.abc import Iterator, Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import zarr
from zarr.core.sync import sync

from orncbf.store.backend import StoreURI, dataset_attributes, open_root, zarr_store
from orncbf.store.errors import StoreError
from orncbf.store.layout import DatasetLayout

TRAINING_FIELDS = ("sdf", "value", "source_index", "transform")


class Sample(NamedTuple):
    sdf: np.ndarray  # (H, W) float32, metres, at cell centres
    value: np.ndarray  # (*patch) float32: V on the central patch
    source_index: int  # the original costmap
    transform: int  # 0-7: which symmetry of the square produced it (0 = identity)


class DatasetReader:
    """Random access to the samples of a dataset store. Pickles as its URI (DataLoader workers)."""

    def __init__(
        self,
        uri: StoreURI,
        storage_options: Mapping[str, Any] | None = None,
        *,
        include_incomplete: bool = False,
    ) -> None:
        self.uri = os.fspath(uri)
        self.storage_options = dict(storage_options) if storage_options else None
        self.include_incomplete = include_incomplete
        root = open_root(zarr_store(self.uri, self.storage_options, read_only=True), mode="r")
        self.attributes = dataset_attributes(root, self.uri)
        assert root is not None  # dataset_attributes raised otherwise
        self._root = root
        self._arrays: dict[str, zarr.Array] = {}
        self.layout = DatasetLayout.from_dict(self.attributes["layout"])
        if include_incomplete:
            self.shards = tuple(range(self.layout.num_shards))
        else:
            self.shards = tuple(np.flatnonzero(self._array("shard_done")[:]).tolist())
        regions = [self.layout.shard_region(k) for k in self.shards]
        self.sample_indices = np.concatenate(
            [np.arange(r.start, r.stop, dtype=np.int64) for r in regions] or [np.zeros(0, np.int64)]
        )
        self._source_indices: np.ndarray | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {
            "uri": self.uri,
            "storage_options": self.storage_options,
            "include_incomplete": self.include_incomplete,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(  # type: ignore[misc]
            state["uri"], state["storage_options"], include_incomplete=state["include_incomplete"]
        )

    def __len__(self) -> int:
        return len(self.sample_indices)

    def __repr__(self) -> str:
        return f"DatasetReader({self.uri!r}, {len(self)} samples in {len(self.shards)} shards)"

    @property
    def spec(self) -> dict[str, Any]:
        """The job spec the store was generated from."""
        return dict(self.attributes["spec"])

    # --- samples -------------------------------------------------------------------
    def sample(self, position: int) -> Sample:
        batch = self.read([position])
        return Sample(batch["sdf"][0], batch["value"][0], int(batch["source_index"][0]), int(batch["transform"][0]))

    def read(
        self, positions: Sequence[int] | np.ndarray, fields: Sequence[str] = TRAINING_FIELDS
    ) -> dict[str, np.ndarray]:
        """`fields` of the samples at reader `positions`, in that order: name -> (B, *sample_shape).

        Reads only the chunks holding those samples (one inner chunk per sample for the
        gridded fields), so a store larger than memory is fine.
        """
        positions = np.asarray(positions)
        if positions.ndim != 1 or not (positions.size == 0 or np.issubdtype(positions.dtype, np.integer)):
            raise StoreError(f"positions must be a 1-D sequence of integers, got {positions.dtype} {positions.shape}")
        positions = positions.astype(np.int64, copy=False)
        if positions.size and (positions.min() < 0 or positions.max() >= len(self)):
            raise IndexError(f"positions {positions.min()}..{positions.max()} outside this reader's 0..{len(self) - 1}")
        known = {f.name for f in self.layout.fields}
        if unknown := sorted(set(fields) - known):
            raise StoreError(f"fields {unknown} are not stored; choose from {sorted(known)}")
        stored, inverse = np.unique(self.sample_indices[positions], return_inverse=True)
        selected = self._read_stored(fields, stored)
        if "source_index" in selected:
            self._refuse_unwritten(selected["source_index"], stored)
        return {name: values[inverse] for name, values in selected.items()}

    def batches(
        self, positions: Sequence[int] | np.ndarray, batch_size: int, fields: Sequence[str] = TRAINING_FIELDS
    ) -> Iterator[dict[str, np.ndarray]]:
        """`read` over consecutive slices of `positions` of `batch_size` (the last may be shorter)."""
        if batch_size < 1:
            raise StoreError(f"batch_size = {batch_size} must be >= 1")
        positions = np.asarray(positions)
        for start in range(0, len(positions), batch_size):
            yield self.read(positions[start : start + batch_size], fields)

    def patch_states(self) -> np.ndarray:
        """Node states of the central patch, (*patch, n), from the stored coordinate arrays."""
        coordinates = [self._array(name)[:] for name in self.layout.state_names]
        return np.stack(np.meshgrid(*coordinates, indexing="ij"), axis=-1)

    # --- splits --------------------------------------------------------------------
    def source_indices(self) -> np.ndarray:
        """The source costmap of every reader position (-1 for unwritten samples, only with
        `include_incomplete`: in a done shard it is a StoreError)."""
        if self._source_indices is None:
            sources = self._read_stored(["source_index"], self.sample_indices)["source_index"]
            self._refuse_unwritten(sources, self.sample_indices)
            self._source_indices = sources
        return self._source_indices

    def _refuse_unwritten(self, source_index: np.ndarray, stored: np.ndarray) -> None:
        """A done shard's sample reading as the fill value −1 was never written: the done mark is wrong."""
        unwritten = source_index < 0
        if self.include_incomplete or not unwritten.any():
            return
        shards = sorted({int(i) // self.layout.samples_per_shard for i in stored[unwritten]})
        raise StoreError(
            f"the dataset store at {self.uri!r} is corrupt: shard(s) {shards[:10]} are marked done but hold "
            f"{int(unwritten.sum())} samples with source_index -1 (never written; e.g. two drivers wrote the "
            "store). Check it with `orncbf datagen status --verify` and regenerate those shards"
        )

    def split(self, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """(train positions, validation positions), grouped by source costmap.

        round(val_fraction · C) of the dataset's C costmaps, drawn with `seed`, are
        validation costmaps; all augmented copies of a costmap fall on the same side. The
        draw depends only on C and the seed, so a costmap keeps its side as shards complete.
        """
        if not 0.0 <= val_fraction < 1.0:
            raise StoreError(f"val_fraction = {val_fraction!r} must be in [0, 1)")
        costmaps = self.layout.num_source_costmaps
        validation = np.random.default_rng(seed).permutation(costmaps)[: round(val_fraction * costmaps)]
        sources = self.source_indices()
        is_validation = np.isin(sources, validation)
        written = sources >= 0
        return np.flatnonzero(written & ~is_validation), np.flatnonzero(written & is_validation)

    def _read_stored(self, fields: Sequence[str], stored: np.ndarray) -> dict[str, np.ndarray]:
        """`fields` at sorted, distinct store indices: every chunk holding one of them is read
        once, as one slice per run of consecutive chunks, all fetched concurrently.

        Slices, not zarr's integer-array (`oindex`) selection: zarr decodes the latter into
        a buffer of the whole shard; a slice of a sharded array fetches and decodes only the
        inner chunks it covers (by byte range on object stores).
        """
        by_name = {f.name: f for f in self.layout.fields}
        if stored.size == 0:
            return {name: np.empty((0, *by_name[name].sample_shape), by_name[name].dtype) for name in fields}
        spans = {name: self._chunk_spans(self.layout.chunk_samples(by_name[name]), stored) for name in fields}
        reads = [self._array(name).async_array.getitem(slice(a, b)) for name in fields for a, b in spans[name]]

        async def fetch_all() -> list[Any]:
            return list(await asyncio.gather(*reads))

        pieces = iter(sync(fetch_all()))
        selected = {}
        for name in fields:
            block = np.concatenate([np.asarray(next(pieces)) for _ in spans[name]])
            covered = np.concatenate([np.arange(a, b) for a, b in spans[name]])
            selected[name] = block[np.searchsorted(covered, stored)]
        return selected

    def _chunk_spans(self, chunk: int, stored: np.ndarray) -> list[tuple[int, int]]:
        """[start, stop) sample ranges of the runs of consecutive chunks that hold `stored`."""
        touched = np.unique(stored // chunk)
        runs = np.split(touched, np.flatnonzero(np.diff(touched) != 1) + 1)
        return [(int(r[0]) * chunk, min((int(r[-1]) + 1) * chunk, self.layout.num_samples)) for r in runs]

    def _array(self, name: str) -> zarr.Array:
        if name not in self._arrays:
            array = self._root[name]
            assert isinstance(array, zarr.Array)
            self._arrays[name] = array
        return self._arrays[name]
