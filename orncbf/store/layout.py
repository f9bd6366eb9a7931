"""Where every sample of a dataset lives: a pure function of the job's sizes (no I/O, no zarr).

A dataset of C source costmaps augmented A-fold (A = 8 dihedral transforms, or 1) holds
N = C·A samples. Transform t of costmap c is sample c·A + t. Shard k is the work item of
one writer: costmaps k·S … k·S + S − 1 (S = shard size, the last shard may be shorter),
hence samples k·S·A … (k+1)·S·A − 1. Every array is stored in pieces of exactly S·A
samples along the sample axis, so a shard's region is a whole number of stored objects
and two writers never touch one object (the Ray Data sink rule: disjoint, aligned regions).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from orncbf.store.errors import StoreError

if TYPE_CHECKING:
    from orncbf.grid import StateGrid

AUGMENT_FACTORS = (1, 8)
# Names the store uses besides the per-sample fields; a state may not take them.
RESERVED_NAMES = ("shard_done", "failures", "sample", "shard")
CELL_DIMS = ("cell_x", "cell_y")  # dimension names of the costmap axes (x is axis 0)
# The target size of a gridded field's inner chunk (`chunk_samples`): at most this many samples
# and, where one sample allows it, at most this many bytes. Not a hard cap: a sample larger than
# MAX_CHUNK_BYTES still gets a chunk of its own.
MAX_CHUNK_SAMPLES = 8
MAX_CHUNK_BYTES = 512 * 1024


@dataclass(frozen=True)
class SampleField:
    """One per-sample array: its dtype, the shape of one sample, the fill value that
    unwritten samples read as, and dimension names after the leading "sample" axis."""

    name: str
    dtype: np.dtype
    sample_shape: tuple[int, ...]
    fill_value: bool | int | float
    dims: tuple[str, ...]

    @property
    def sample_bytes(self) -> int:
        return self.dtype.itemsize * int(np.prod(self.sample_shape, dtype=np.int64))


@dataclass(frozen=True)
class DatasetLayout:
    """The sizes that fix a store's arrays and the shard → sample-region map.

    `patch_shape` is the shape of V on the central patch, one entry per state, e.g.
    (16, 16, 30) for (px, py, theta); `patch_coordinates[d]` are the node coordinates of
    state d on that patch (positions in metres, angles in rad, velocities in m/s).
    """

    num_source_costmaps: int
    augment_factor: int
    shard_costmaps: int
    costmap_shape: tuple[int, int]
    patch_shape: tuple[int, ...]
    state_names: tuple[str, ...]
    patch_coordinates: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        for name in ("num_source_costmaps", "augment_factor", "shard_costmaps"):
            count = getattr(self, name)
            if not isinstance(count, int | np.integer) or isinstance(count, bool) or count < 1:
                raise StoreError(f"{name} = {count!r} must be an integer >= 1")
            object.__setattr__(self, name, int(count))
        # Normalise so that layouts built from numpy arrays, lists or JSON compare equal.
        object.__setattr__(self, "costmap_shape", tuple(int(n) for n in self.costmap_shape))
        object.__setattr__(self, "patch_shape", tuple(int(n) for n in self.patch_shape))
        object.__setattr__(self, "state_names", tuple(str(s) for s in self.state_names))
        object.__setattr__(
            self,
            "patch_coordinates",
            tuple(tuple(float(v) for v in np.asarray(c).reshape(-1)) for c in self.patch_coordinates),
        )
        self._validate()

    @classmethod
    def for_grid(
        cls,
        grid: StateGrid,
        patch: tuple[int, int],
        *,
        num_source_costmaps: int,
        augment_factor: int,
        shard_costmaps: int,
    ) -> DatasetLayout:
        """The layout of a dataset solved on `grid` (positional nodes = costmap cells)."""
        from orncbf.grid import central_patch_slices

        slices = central_patch_slices(grid.shape, patch)
        coordinates = tuple(tuple(c[s].tolist()) for c, s in zip(grid.coordinates, slices, strict=True))
        return cls(
            num_source_costmaps=num_source_costmaps,
            augment_factor=augment_factor,
            shard_costmaps=shard_costmaps,
            costmap_shape=(grid.shape[0], grid.shape[1]),
            patch_shape=tuple(len(c) for c in coordinates),
            state_names=grid.state_names,
            patch_coordinates=coordinates,
        )

    # --- sizes and the shard map -----------------------------------------------------
    @property
    def num_samples(self) -> int:
        return self.num_source_costmaps * self.augment_factor

    @property
    def samples_per_shard(self) -> int:
        """The sample-axis length of every stored piece (the last shard may fill it partly)."""
        return self.shard_costmaps * self.augment_factor

    @property
    def num_shards(self) -> int:
        return -(-self.num_source_costmaps // self.shard_costmaps)

    def shard_region(self, shard_index: int) -> slice:
        """The samples shard `shard_index` writes: slice(start, stop) with step 1."""
        self._check_shard(shard_index)
        start = shard_index * self.samples_per_shard
        return slice(start, min(start + self.samples_per_shard, self.num_samples))

    def shard_costmaps_range(self, shard_index: int) -> range:
        """The source costmap indices of shard `shard_index`."""
        self._check_shard(shard_index)
        start = shard_index * self.shard_costmaps
        return range(start, min(start + self.shard_costmaps, self.num_source_costmaps))

    def sample_index(self, source_index: int, transform: int) -> int:
        """Where transform `transform` of costmap `source_index` is stored."""
        if not 0 <= transform < self.augment_factor:
            raise StoreError(f"transform = {transform} must be in [0, {self.augment_factor})")
        if not 0 <= source_index < self.num_source_costmaps:
            raise StoreError(f"source_index = {source_index} must be in [0, {self.num_source_costmaps})")
        return source_index * self.augment_factor + transform

    def shard_of_sample(self, sample_index: int) -> int:
        if not 0 <= sample_index < self.num_samples:
            raise StoreError(f"sample index {sample_index} must be in [0, {self.num_samples})")
        return sample_index // self.samples_per_shard

    # --- arrays ----------------------------------------------------------------------
    @property
    def fields(self) -> tuple[SampleField, ...]:
        """Every per-sample array a shard writes, in the order they are written."""
        cells = CELL_DIMS
        nan = float("nan")
        return (
            SampleField("occupancy", np.dtype(bool), self.costmap_shape, False, cells),
            SampleField("sdf", np.dtype(np.float32), self.costmap_shape, nan, cells),
            SampleField("value", np.dtype(np.float32), self.patch_shape, nan, self.state_names),
            SampleField("source_index", np.dtype(np.int64), (), -1, ()),
            SampleField("transform", np.dtype(np.int8), (), -1, ()),
            SampleField("converged", np.dtype(bool), (), False, ()),
            SampleField("final_time", np.dtype(np.float32), (), nan, ()),
            SampleField("last_delta", np.dtype(np.float32), (), nan, ()),
            SampleField("solve_seconds", np.dtype(np.float32), (), nan, ()),
        )

    def chunk_samples(self, field: SampleField) -> int:
        """Samples per separately decodable chunk of `field` (a zarr inner chunk for gridded fields).

        Per-sample fields are one chunk per shard. A gridded field takes the most samples,
        up to 8, that divide the shard and fit in 512 KiB: zarr's cost per chunk
        (~1-2 ms on this project's CPUs) then stays small next to decoding (Dubins 16x16x30
        V: 8 samples, 240 KiB), while a large sample (double integrator V, 400 KiB) is
        fetched alone.
        """
        if not field.sample_shape:
            return self.samples_per_shard
        fits = max(1, min(MAX_CHUNK_SAMPLES, MAX_CHUNK_BYTES // field.sample_bytes))
        return max(d for d in range(1, fits + 1) if self.samples_per_shard % d == 0)

    def shard_arrays(self, shard_index: int, arrays: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """`arrays` checked against shard `shard_index` and cast to the stored dtypes.

        Every field is required, each of shape (shard samples, *sample_shape); dtypes must
        cast within their kind (float64 → float32, int → int8); `source_index` must name
        the shard's own costmaps and `transform` must be below the augment factor.
        """
        region = self.shard_region(shard_index)
        expected = {f.name for f in self.fields}
        if set(arrays) != expected:
            missing, extra = sorted(expected - set(arrays)), sorted(set(arrays) - expected)
            raise StoreError(
                f"shard {shard_index} arrays: missing {missing}, unexpected {extra}; "
                f"a shard writes exactly {sorted(expected)}"
            )
        cast: dict[str, np.ndarray] = {}
        for field in self.fields:
            given = np.asarray(arrays[field.name])
            shape = (region.stop - region.start, *field.sample_shape)
            if given.shape != shape:
                raise StoreError(f"shard {shard_index} {field.name}: shape {given.shape}, expected {shape}")
            if not np.can_cast(given.dtype, field.dtype, casting="same_kind"):
                raise StoreError(
                    f"shard {shard_index} {field.name}: dtype {given.dtype} does not cast to {field.dtype}"
                )
            cast[field.name] = given
        sources = self.shard_costmaps_range(shard_index)
        if not np.all((cast["source_index"] >= sources.start) & (cast["source_index"] < sources.stop)):
            raise StoreError(
                f"shard {shard_index} source_index: values {np.unique(cast['source_index']).tolist()} "
                f"must be this shard's costmaps [{sources.start}, {sources.stop})"
            )
        if not np.all((cast["transform"] >= 0) & (cast["transform"] < self.augment_factor)):
            raise StoreError(
                f"shard {shard_index} transform: values {np.unique(cast['transform']).tolist()} "
                f"must be in [0, {self.augment_factor})"
            )
        return {f.name: cast[f.name].astype(f.dtype, copy=False) for f in self.fields}

    # --- serialisation ---------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able; `DatasetLayout.from_dict(layout.to_dict()) == layout`."""
        return {
            "num_source_costmaps": self.num_source_costmaps,
            "augment_factor": self.augment_factor,
            "shard_costmaps": self.shard_costmaps,
            "costmap_shape": list(self.costmap_shape),
            "patch_shape": list(self.patch_shape),
            "state_names": list(self.state_names),
            "patch_coordinates": [list(c) for c in self.patch_coordinates],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DatasetLayout:
        return cls(**{k: data[k] for k in cls.__dataclass_fields__})

    # --- checks ----------------------------------------------------------------------
    def _check_shard(self, shard_index: int) -> None:
        if not 0 <= shard_index < self.num_shards:
            raise StoreError(f"shard_index = {shard_index} must be in [0, {self.num_shards})")

    def _validate(self) -> None:
        if self.augment_factor not in AUGMENT_FACTORS:
            raise StoreError(
                f"augment_factor = {self.augment_factor!r} must be one of {AUGMENT_FACTORS} "
                "(8 dihedral transforms, or none)"
            )
        _check_sizes("costmap_shape", self.costmap_shape, ndim=2)
        _check_sizes("patch_shape", self.patch_shape, ndim=len(self.state_names))
        if len(self.state_names) < 2:
            raise StoreError(f"state_names = {self.state_names} must name at least the two positions")
        taken = {f.name for f in self.fields} | {*CELL_DIMS, *RESERVED_NAMES}
        for name in self.state_names:
            if not name.isidentifier() or name in taken:
                raise StoreError(
                    f"state name {name!r} cannot name a coordinate array: it must be an identifier "
                    f"other than {sorted(taken)}"
                )
        if len(set(self.state_names)) != len(self.state_names):
            raise StoreError(f"state_names = {self.state_names} must be distinct")
        lengths = tuple(len(c) for c in self.patch_coordinates)
        if lengths != self.patch_shape:
            raise StoreError(f"patch_coordinates have {lengths} nodes per state but patch_shape = {self.patch_shape}")


def _check_sizes(name: str, sizes: Sequence[int], ndim: int) -> None:
    if len(sizes) != ndim or any(n < 1 for n in sizes):
        raise StoreError(f"{name} = {tuple(sizes)} must be {ndim} sizes, each >= 1")
