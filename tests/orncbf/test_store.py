"""The dataset store: the pure shard map, zarr round trips, the reader, and S3 on loopback.

The first section needs neither zarr nor Ray: it checks `DatasetLayout` alone.
"""

import pickle
import subprocess
import sys
import tracemalloc
import uuid
from pathlib import Path

import fsspec
import numpy as np
import pytest
import zarr
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orncbf.dynamics import DubinsCar
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.store import DatasetLayout, DatasetReader, DatasetStore, StoreError, create_store
from orncbf.store.attributes import CREATING_MARKER

# --- shared: random layouts and shard contents ------------------------------------------
STATE_NAMES = {3: ("px", "py", "theta"), 4: ("px", "py", "vx", "vy")}


@st.composite
def layouts(draw: st.DrawFn, max_costmaps: int = 5) -> DatasetLayout:
    ndim = draw(st.sampled_from(sorted(STATE_NAMES)))
    patch = tuple(draw(st.integers(1, 3)) for _ in range(ndim))
    return DatasetLayout(
        num_source_costmaps=draw(st.integers(1, max_costmaps)),
        augment_factor=draw(st.sampled_from([1, 8])),
        shard_costmaps=draw(st.integers(1, 3)),
        costmap_shape=(draw(st.integers(1, 6)), draw(st.integers(1, 6))),
        patch_shape=patch,
        state_names=STATE_NAMES[ndim],
        patch_coordinates=tuple(np.linspace(-1.0, 1.0, n) for n in patch),
    )


def tiny_layout(num_source_costmaps: int = 5, augment_factor: int = 8, shard_costmaps: int = 2) -> DatasetLayout:
    """5 costmaps in shards of 2: three shards, the last one partial."""
    return DatasetLayout(
        num_source_costmaps=num_source_costmaps,
        augment_factor=augment_factor,
        shard_costmaps=shard_costmaps,
        costmap_shape=(6, 5),
        patch_shape=(2, 2, 3),
        state_names=("px", "py", "theta"),
        patch_coordinates=((-0.05, 0.05), (-0.05, 0.05), (-np.pi, -np.pi / 3, np.pi / 3)),
    )


def random_shard(layout: DatasetLayout, shard_index: int, seed: int) -> dict[str, np.ndarray]:
    """Every field of one shard, floats salted with NaN, ±inf and -0.0."""
    rng = np.random.default_rng(seed)
    region = layout.shard_region(shard_index)
    samples = np.arange(region.start, region.stop)
    arrays: dict[str, np.ndarray] = {
        "source_index": samples // layout.augment_factor,
        "transform": samples % layout.augment_factor,
    }
    for field in layout.fields:
        if field.name in arrays:
            continue
        shape = (len(samples), *field.sample_shape)
        if field.dtype == np.bool_:
            arrays[field.name] = rng.random(shape) < 0.3
        else:
            values = rng.normal(size=shape).astype(field.dtype)
            specials = np.array([np.nan, np.inf, -np.inf, -0.0], dtype=field.dtype)
            salt = rng.random(shape) < 0.05
            values[salt] = rng.choice(specials, size=int(salt.sum()))
            arrays[field.name] = values
    return arrays


def store_files(root: Path) -> dict[str, bytes]:
    """Every object of a local store by relative path."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# --- DatasetLayout (pure) -------------------------------------------------------------
@given(layouts(max_costmaps=40))
def test_shard_regions_partition_the_samples_on_chunk_boundaries(layout: DatasetLayout) -> None:
    regions = [layout.shard_region(k) for k in range(layout.num_shards)]
    covered = np.concatenate([np.arange(r.start, r.stop) for r in regions])
    np.testing.assert_array_equal(covered, np.arange(layout.num_samples))  # disjoint, in order, complete
    for r in regions:
        assert r.step is None
        assert r.start % layout.samples_per_shard == 0  # every region starts a stored piece
        assert r.stop - r.start == layout.samples_per_shard or r.stop == layout.num_samples
    assert layout.num_samples == layout.num_source_costmaps * layout.augment_factor


@given(layouts(max_costmaps=40))
def test_a_shard_holds_exactly_the_samples_of_its_costmaps(layout: DatasetLayout) -> None:
    for k in range(layout.num_shards):
        expected = [
            layout.sample_index(c, t) for c in layout.shard_costmaps_range(k) for t in range(layout.augment_factor)
        ]
        region = layout.shard_region(k)
        assert expected == list(range(region.start, region.stop))
        assert {layout.shard_of_sample(i) for i in expected} == {k}


def test_the_shard_map_by_hand() -> None:
    layout = tiny_layout(num_source_costmaps=5, augment_factor=8, shard_costmaps=2)
    assert (layout.num_samples, layout.num_shards, layout.samples_per_shard) == (40, 3, 16)
    assert [layout.shard_region(k) for k in range(3)] == [slice(0, 16), slice(16, 32), slice(32, 40)]
    assert layout.shard_costmaps_range(2) == range(4, 5)
    with pytest.raises(StoreError, match=r"shard_index = 3 must be in \[0, 3\)"):
        layout.shard_region(3)


@given(layouts())
def test_layout_round_trips_through_its_dict(layout: DatasetLayout) -> None:
    assert DatasetLayout.from_dict(layout.to_dict()) == layout


def test_layout_for_a_state_grid_takes_the_central_patch_coordinates() -> None:
    grid = StateGrid.for_costmap(DubinsCar(), (20, 20, 8), 0.1)
    layout = DatasetLayout.for_grid(grid, (4, 4), num_source_costmaps=3, augment_factor=8, shard_costmaps=2)
    slices = central_patch_slices(grid.shape, (4, 4))
    assert layout.patch_shape == (4, 4, 8)
    assert layout.state_names == ("px", "py", "theta")
    assert layout.costmap_shape == (20, 20)
    for stored, full, window in zip(layout.patch_coordinates, grid.coordinates, slices, strict=True):
        np.testing.assert_array_equal(stored, full[window])


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"augment_factor": 4}, r"augment_factor = 4 must be one of \(1, 8\)"),
        ({"shard_costmaps": 0}, "shard_costmaps = 0 must be an integer >= 1"),
        ({"num_source_costmaps": 2.5}, "num_source_costmaps = 2.5 must be an integer"),
        ({"patch_shape": (2, 2)}, r"patch_shape = \(2, 2\) must be 3 sizes"),
        ({"state_names": ("px", "py", "sdf")}, "state name 'sdf' cannot name a coordinate array"),
        ({"state_names": ("px", "px", "theta")}, "must be distinct"),
        ({"patch_coordinates": ((0.0,), (0.0, 1.0), (0.0, 1.0, 2.0))}, r"patch_coordinates have \(1, 2, 3\) nodes"),
    ],
)
def test_invalid_layouts_name_the_field(overrides: dict, message: str) -> None:
    arguments = tiny_layout().to_dict() | overrides
    with pytest.raises(StoreError, match=message):
        DatasetLayout(**arguments)


def test_shard_arrays_cast_to_the_stored_dtypes() -> None:
    layout = tiny_layout()
    arrays = random_shard(layout, 1, seed=0)
    arrays["sdf"] = arrays["sdf"].astype(np.float64)
    checked = layout.shard_arrays(1, arrays)
    assert {name: a.dtype for name, a in checked.items()} == {f.name: f.dtype for f in layout.fields}
    np.testing.assert_array_equal(checked["sdf"], arrays["sdf"].astype(np.float32))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda a: a.pop("value"), r"missing \['value'\]"),
        (lambda a: a.update(extra=np.zeros(16)), r"unexpected \['extra'\]"),
        (lambda a: a.update(sdf=a["sdf"][:-1]), r"sdf: shape \(15, 6, 5\), expected \(16, 6, 5\)"),
        (lambda a: a.update(occupancy=a["occupancy"].astype(float)), "occupancy: dtype float64 does not cast"),
        (lambda a: a.update(source_index=a["source_index"] - 2), r"must be this shard's costmaps \[2, 4\)"),
        (lambda a: a.update(transform=a["transform"] + 1), r"transform: values .* must be in \[0, 8\)"),
    ],
)
def test_shard_arrays_that_do_not_fit_are_refused_by_name(change, message: str) -> None:
    layout = tiny_layout()
    arrays = random_shard(layout, 1, seed=0)
    change(arrays)
    with pytest.raises(StoreError, match=message):
        layout.shard_arrays(1, arrays)


@given(layouts(max_costmaps=40))
def test_chunks_divide_the_shard_and_stay_small(layout: DatasetLayout) -> None:
    for field in layout.fields:
        chunk = layout.chunk_samples(field)
        assert layout.samples_per_shard % chunk == 0
        if field.sample_shape:
            assert 1 <= chunk <= 8 and (chunk == 1 or chunk * field.sample_bytes <= 512 * 1024)
        else:
            assert chunk == layout.samples_per_shard


def test_chunk_sizes_of_the_paper_presets() -> None:
    def chunks(patch, cells, augment=8, shard=10):
        names = ("px", "py", "theta") if len(patch) == 3 else ("px", "py", "vx", "vy")
        layout = DatasetLayout(2500, augment, shard, (cells, cells), patch, names, tuple(range(n) for n in patch))
        return {f.name: layout.chunk_samples(f) for f in layout.fields[:3]}

    assert chunks((16, 16, 30), 100) == {"occupancy": 8, "sdf": 8, "value": 8}  # V: 30 KiB per sample
    assert chunks((16, 16, 20, 20), 80) == {"occupancy": 8, "sdf": 8, "value": 1}  # V: 400 KiB per sample
    assert chunks((16, 16, 30), 100, augment=1, shard=10)["sdf"] == 5  # must divide the 10-sample shard


def test_sample_index_refuses_transforms_beyond_the_augment_factor() -> None:
    with pytest.raises(StoreError, match=r"transform = 1 must be in \[0, 1\)"):
        tiny_layout(augment_factor=1).sample_index(0, 1)


def test_layout_imports_no_zarr() -> None:
    code = "import sys, orncbf.store; orncbf.store.DatasetLayout; assert 'zarr' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[2])


# --- writing and reading back ---------------------------------------------------------
SPEC = {"name": "tiny", "seed": 3, "solver": {"accuracy": "high", "tolerance": 0.001}, "grid": {"shape": [6, 5, 3]}}
# Each example creates a store of ~12 arrays on disk (~0.1 s): few examples, no deadline.
store_examples = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def assert_reads_back(
    reader: DatasetReader, written: dict[int, dict[str, np.ndarray]], positions: list[int] | None = None
) -> None:
    """The samples at reader `positions` (default: all) equal what was written for them (NaN == NaN)."""
    layout = reader.layout
    positions = list(range(len(reader))) if positions is None else positions
    names = [f.name for f in layout.fields]
    batch = reader.read(positions, fields=names)
    for name in names:
        assert batch[name].shape == (len(positions), *layout.fields[names.index(name)].sample_shape)
    for row, position in enumerate(positions):
        sample = int(reader.sample_indices[position])
        k = layout.shard_of_sample(sample)
        for name in names:
            expected = written[k][name][sample - layout.shard_region(k).start]
            np.testing.assert_array_equal(batch[name][row], expected, err_msg=name)


def write_unmarked(uri: Path, layout: DatasetLayout, shard_index: int, arrays: dict[str, np.ndarray]) -> None:
    """What a writer killed after its data but before its completion record leaves behind."""
    root = zarr.open_group(uri, mode="r+")
    for name, values in layout.shard_arrays(shard_index, arrays).items():
        root[name][layout.shard_region(shard_index)] = values


@store_examples
@given(layout=layouts(), data=st.data())
def test_shards_written_in_any_order_read_back_equal(tmp_path_factory, layout: DatasetLayout, data) -> None:
    uri = tmp_path_factory.mktemp("store") / "dataset.zarr"
    store = create_store(uri, layout, SPEC)
    order = data.draw(st.permutations(range(layout.num_shards)))
    unmarked = set(data.draw(st.sets(st.sampled_from(range(layout.num_shards)))))
    written = {k: random_shard(layout, k, seed=k) for k in range(layout.num_shards)}
    for k in order:
        if k in unmarked:
            write_unmarked(uri, layout, k, written[k])
        else:
            store.write_shard(k, written[k])

    done = sorted(set(range(layout.num_shards)) - unmarked)
    reader = DatasetReader(uri)
    assert reader.shards == tuple(done)
    assert len(reader) == sum(len(layout.shard_costmaps_range(k)) * layout.augment_factor for k in done)
    status = store.status()
    assert (status["shards_done"], status["samples_done"], status["complete"]) == (len(done), len(reader), not unmarked)
    assert store.completed_shards() == done
    assert store.pending_shards() == sorted(unmarked)
    assert_reads_back(reader, {k: written[k] for k in done})
    if len(reader):  # any order, with repeats
        assert_reads_back(reader, written, data.draw(st.lists(st.integers(0, len(reader) - 1), max_size=20)))


def test_memory_and_file_urls_round_trip(tmp_path) -> None:
    layout = tiny_layout()
    for uri in (f"memory://{uuid.uuid4().hex}/dataset.zarr", f"file://{tmp_path}/dataset.zarr"):
        store = create_store(uri, layout, SPEC)
        arrays = random_shard(layout, 2, seed=7)
        store.write_shard(2, arrays)
        reader = DatasetReader(uri)
        assert len(reader) == 8
        assert_reads_back(reader, {2: arrays})
        if uri.startswith("memory://"):
            fsspec.filesystem("memory").rm(uri.removeprefix("memory://").split("/")[0], recursive=True)
    assert (tmp_path / "dataset.zarr" / "zarr.json").is_file()  # file:// is the local store


def test_rewriting_a_shard_leaves_identical_bytes(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "a.zarr", layout, SPEC)
    for k in (2, 0):  # the partial last shard and a full one
        store.write_shard(k, random_shard(layout, k, seed=k))
    before = store_files(tmp_path / "a.zarr")
    for k in (2, 0):
        store.write_shard(k, random_shard(layout, k, seed=k))
    assert store_files(tmp_path / "a.zarr") == before


def test_write_order_and_failures_do_not_change_the_stored_bytes(tmp_path) -> None:
    layout = tiny_layout()
    forward = create_store(tmp_path / "forward.zarr", layout, SPEC)
    backward = create_store(tmp_path / "backward.zarr", layout, SPEC)
    for k in range(layout.num_shards):
        forward.write_shard(k, random_shard(layout, k, seed=k))
    backward.record_shard_failure(1, "RuntimeError: solver diverged")
    for k in reversed(range(layout.num_shards)):
        backward.write_shard(k, random_shard(layout, k, seed=k))
    a, b = store_files(tmp_path / "forward.zarr"), store_files(tmp_path / "backward.zarr")
    del a["zarr.json"], b["zarr.json"]  # the root attributes carry the creation time
    assert a == b


def test_failures_are_recorded_until_the_shard_is_written(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    root_metadata = (tmp_path / "d.zarr" / "zarr.json").read_bytes()
    store.record_shard_failure(1, "first error")
    store.record_shard_failure(1, "Traceback ...\nValueError: costmap 3 crashed the solver")
    store.record_shard_failure(2, "another")
    status = store.status()
    assert status["shards_done"] == 0 and not status["complete"]
    assert status["failures"] == [
        {
            "shard": 1,
            "samples": [16, 32],
            "costmaps": [2, 4],
            "error": "Traceback ...\nValueError: costmap 3 crashed the solver",
        },
        {"shard": 2, "samples": [32, 40], "costmaps": [4, 5], "error": "another"},
    ]
    assert len(DatasetReader(tmp_path / "d.zarr")) == 0
    store.write_shard(1, random_shard(layout, 1, seed=1))
    assert [f["shard"] for f in store.status()["failures"]] == [2]
    assert (tmp_path / "d.zarr" / "zarr.json").read_bytes() == root_metadata  # workers never touch it
    # The record is plain zarr: a group per failed shard, the error in its attributes.
    assert zarr.open_group(tmp_path / "d.zarr", mode="r")["failures/2"].attrs["error"] == "another"


def test_finalise_needs_every_shard_and_stamps_once(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    store.write_shard(0, random_shard(layout, 0, seed=0))
    with pytest.raises(StoreError, match=r"2 of 3 shards are not done \(first: \[1, 2\]\)"):
        store.finalise()
    for k in (1, 2):
        store.write_shard(k, random_shard(layout, k, seed=k))
    assert store.finalise()["complete"]
    finished = store.attributes["finished"]
    assert finished is not None
    again = create_store(tmp_path / "d.zarr", layout, SPEC)
    again.finalise()
    assert DatasetReader(tmp_path / "d.zarr").attributes["finished"] == finished


def test_attributes_carry_the_spec_hash_versions_and_layout(tmp_path) -> None:
    layout = tiny_layout()
    create_store(tmp_path / "d.zarr", layout, SPEC)
    attributes = zarr.open_group(tmp_path / "d.zarr", mode="r").attrs.asdict()
    assert attributes["spec"] == SPEC
    assert attributes["spec_hash"].startswith("sha256:") and len(attributes["spec_hash"]) == 7 + 64
    assert attributes["schema_version"] == 1
    assert attributes["package_versions"]["zarr"] == zarr.__version__
    assert attributes["layout"] == layout.to_dict()
    assert attributes["created"] and attributes["finished"] is None


def test_reopening_with_the_same_spec_keeps_the_shards(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    store.write_shard(1, random_shard(layout, 1, seed=1))
    created = store.attributes["created"]
    reordered = dict(reversed(list(SPEC.items())))  # key order does not change the hash
    again = create_store(tmp_path / "d.zarr", tiny_layout(), reordered)
    assert again.completed_shards() == [1]
    assert again.attributes["created"] == created


def test_a_different_spec_is_refused_naming_the_keys(tmp_path) -> None:
    create_store(tmp_path / "d.zarr", tiny_layout(), SPEC)
    changed = SPEC | {"seed": 4, "solver": {"accuracy": "low", "tolerance": 0.001}, "augment": "none"}
    with pytest.raises(StoreError) as refused:
        create_store(tmp_path / "d.zarr", tiny_layout(), changed)
    message = str(refused.value)
    assert "different spec" in message
    assert "seed: stored 3, given 4" in message
    assert 'solver: stored {"accuracy": "high", "tolerance": 0.001}, given {"accuracy": "low"' in message
    assert 'augment: stored "<absent>", given "none"' in message
    assert "name" not in message.split("differing keys:")[1]  # unchanged keys are not listed


def test_the_same_spec_with_another_layout_is_refused(tmp_path) -> None:
    create_store(tmp_path / "d.zarr", tiny_layout(shard_costmaps=2), SPEC)
    with pytest.raises(StoreError, match="another layout: shard_costmaps: stored 2, given 3"):
        create_store(tmp_path / "d.zarr", tiny_layout(shard_costmaps=3), SPEC)


def test_an_interrupted_creation_is_redone_and_a_foreign_group_refused(tmp_path) -> None:
    interrupted = zarr.create_group(tmp_path / "half.zarr", attributes={"creating": CREATING_MARKER})
    interrupted.create_array("sdf", shape=(3,), dtype="f4")
    with pytest.raises(StoreError, match="was not fully created"):
        DatasetReader(tmp_path / "half.zarr")
    store = create_store(tmp_path / "half.zarr", tiny_layout(), SPEC)
    assert store.layout == tiny_layout() and store.status()["shards_total"] == 3

    zarr.create_group(tmp_path / "foreign.zarr", attributes={"owner": "someone"})
    with pytest.raises(StoreError, match="is not an orncbf dataset"):
        create_store(tmp_path / "foreign.zarr", tiny_layout(), SPEC)

    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("keep me")
    create_store(tmp_path / "busy", tiny_layout(), SPEC)
    assert (tmp_path / "busy" / "notes.txt").read_text() == "keep me"  # a fresh location is never cleared


def test_writing_bad_arrays_or_shards_is_refused(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    arrays = random_shard(layout, 0, seed=0)
    with pytest.raises(StoreError, match=r"shard_index = 3 must be in \[0, 3\)"):
        store.write_shard(3, arrays)
    with pytest.raises(StoreError, match=r"missing \['converged'\]"):
        store.write_shard(0, {k: v for k, v in arrays.items() if k != "converged"})
    assert store.completed_shards() == []
    with pytest.raises(StoreError, match="storage_options .* only apply to fsspec URLs"):
        create_store(tmp_path / "e.zarr", layout, SPEC, storage_options={"anon": True})
    with pytest.raises(StoreError, match="spec must be JSON-able"):
        create_store(tmp_path / "f.zarr", layout, {"seed": object()})
    with pytest.raises(StoreError, match="no dataset store at"):
        DatasetReader(tmp_path / "missing.zarr")


def test_stores_and_readers_pickle_as_their_uri(tmp_path) -> None:
    layout = tiny_layout()
    store = pickle.loads(pickle.dumps(create_store(tmp_path / "d.zarr", layout, SPEC)))
    assert isinstance(store, DatasetStore)
    store.write_shard(2, random_shard(layout, 2, seed=2))
    reader = pickle.loads(pickle.dumps(DatasetReader(tmp_path / "d.zarr")))
    assert len(reader) == 8 and reader.shards == (2,)


# --- the reader -----------------------------------------------------------------------
@store_examples
@given(
    layout=layouts(max_costmaps=12),
    done=st.sets(st.integers(0, 11)),
    val_fraction=st.floats(0.0, 0.95),
    seed=st.integers(0, 2**32 - 1),
)
def test_splits_never_straddle_a_costmap(tmp_path_factory, layout, done, val_fraction, seed) -> None:
    uri = tmp_path_factory.mktemp("split") / "d.zarr"
    store = create_store(uri, layout, SPEC)
    done = sorted(k for k in done if k < layout.num_shards)
    for k in done:
        store.write_shard(k, random_shard(layout, k, seed=k))
    reader = DatasetReader(uri)
    train, validation = reader.split(val_fraction, seed)
    np.testing.assert_array_equal(np.sort(np.concatenate([train, validation])), np.arange(len(reader)))
    sources = reader.source_indices()
    assert not set(sources[train]) & set(sources[validation])
    # Drawn over the whole dataset: as more shards complete, no costmap changes side.
    for k in range(layout.num_shards):
        store.write_shard(k, random_shard(layout, k, seed=k))
    full = DatasetReader(uri)
    full_train, full_validation = full.split(val_fraction, seed)
    assert len(np.unique(full.source_indices()[full_validation])) == round(val_fraction * layout.num_source_costmaps)
    assert set(sources[validation]) <= set(full.source_indices()[full_validation])
    assert set(sources[train]) <= set(full.source_indices()[full_train])


def test_sample_returns_the_training_targets(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    arrays = random_shard(layout, 1, seed=1)
    store.write_shard(1, arrays)
    sdf, value, source_index, transform = DatasetReader(tmp_path / "d.zarr").sample(11)
    np.testing.assert_array_equal(sdf, arrays["sdf"][11])
    np.testing.assert_array_equal(value, arrays["value"][11])
    assert (sdf.shape, value.shape, sdf.dtype, value.dtype) == ((6, 5), (2, 2, 3), np.float32, np.float32)
    assert (source_index, transform) == (2 + 11 // 8, 11 % 8)  # position 11 = store sample 27


def test_batches_follow_the_requested_order_with_repeats(tmp_path) -> None:
    layout = tiny_layout()
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    written = {k: random_shard(layout, k, seed=k) for k in (0, 2)}
    for k, arrays in written.items():
        store.write_shard(k, arrays)
    reader = DatasetReader(tmp_path / "d.zarr")
    everything = {name: np.concatenate([written[0][name], written[2][name]]) for name in written[0]}
    positions = np.array([23, 0, 17, 0, 5, 16, 9])
    batches = list(reader.batches(positions, batch_size=3, fields=("sdf", "value", "converged")))
    assert [len(b["sdf"]) for b in batches] == [3, 3, 1]
    for name in ("sdf", "value", "converged"):
        np.testing.assert_array_equal(np.concatenate([b[name] for b in batches]), everything[name][positions])
    assert {name: a.shape for name, a in reader.read([]).items()} == {
        "sdf": (0, 6, 5),
        "value": (0, 2, 2, 3),
        "source_index": (0,),
        "transform": (0,),
    }
    with pytest.raises(IndexError, match="outside this reader's 0..23"):
        reader.read([24])
    with pytest.raises(StoreError, match=r"fields \['V'\] are not stored"):
        reader.read([0], fields=("V",))


def test_include_incomplete_shows_unwritten_samples_as_fill_values(tmp_path) -> None:
    layout = tiny_layout()
    create_store(tmp_path / "d.zarr", layout, SPEC)
    reader = DatasetReader(tmp_path / "d.zarr", include_incomplete=True)
    assert len(reader) == layout.num_samples
    batch = reader.read([0, 39], fields=("sdf", "source_index", "converged"))
    assert np.isnan(batch["sdf"]).all() and (batch["source_index"] == -1).all() and not batch["converged"].any()
    assert [len(part) for part in reader.split(0.5, seed=0)] == [0, 0]  # unwritten samples are in neither


def test_patch_states_match_the_state_grid(tmp_path) -> None:
    grid = StateGrid.for_costmap(DubinsCar(), (20, 20, 8), 0.1)
    layout = DatasetLayout.for_grid(grid, (4, 4), num_source_costmaps=2, augment_factor=1, shard_costmaps=1)
    create_store(tmp_path / "d.zarr", layout, SPEC)
    states = DatasetReader(tmp_path / "d.zarr").patch_states()
    assert states.shape == (4, 4, 8, 3)
    np.testing.assert_array_equal(states, grid.states(central_patch_slices(grid.shape, (4, 4))))


def test_reading_a_batch_does_not_load_whole_arrays(tmp_path) -> None:
    layout = DatasetLayout(
        num_source_costmaps=64,
        augment_factor=8,
        shard_costmaps=64,
        costmap_shape=(8, 8),
        patch_shape=(16, 16, 30),
        state_names=("px", "py", "theta"),
        patch_coordinates=(np.arange(16.0), np.arange(16.0), np.arange(30.0)),
    )
    store = create_store(tmp_path / "d.zarr", layout, SPEC)
    for k in range(layout.num_shards):
        store.write_shard(k, random_shard(layout, k, seed=k))
    reader = DatasetReader(tmp_path / "d.zarr")
    shard_value_bytes = layout.samples_per_shard * 16 * 16 * 30 * 4  # 15.7 MB in one zarr shard
    reader.read([0, 1])  # warm metadata caches
    tracemalloc.start()
    batch = reader.read([3, 500])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert batch["value"].shape == (2, 16, 16, 30)
    # Two inner chunks of 8 samples (0.5 MB, ~4x that while decoding), not the shard around them.
    assert peak < shard_value_bytes / 4, f"peak {peak} B reading 2 samples; the shard of V is {shard_value_bytes} B"


# --- S3 on loopback (moto's server speaks the real S3 API) ----------------------------
@pytest.fixture(scope="module")
def s3_endpoint():
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    with pytest.MonkeyPatch.context() as env:
        for name, value in {
            "AWS_ACCESS_KEY_ID": "testing",
            "AWS_SECRET_ACCESS_KEY": "testing",
            "AWS_DEFAULT_REGION": "us-east-1",
        }.items():
            env.setenv(name, value)
        env.delenv("AWS_PROFILE", raising=False)
        yield f"http://{host}:{port}"
    server.stop()


def test_s3_round_trip(s3_endpoint) -> None:
    import boto3

    boto3.client("s3", endpoint_url=s3_endpoint).create_bucket(Bucket="datasets")
    options = {"endpoint_url": s3_endpoint}
    uri = "s3://datasets/runs/tiny.zarr"
    layout = tiny_layout()
    store = create_store(uri, layout, SPEC, storage_options=options)
    written = {k: random_shard(layout, k, seed=k) for k in (2, 0)}
    for k, arrays in written.items():
        store.write_shard(k, arrays)
    store.record_shard_failure(1, "worker lost")
    assert store.status() | {"failures": None} == {
        "shards_total": 3,
        "shards_done": 2,
        "samples_done": 24,
        "complete": False,
        "failures": None,
    }
    assert [f["error"] for f in store.status()["failures"]] == ["worker lost"]

    reader = DatasetReader(uri, storage_options=options)
    assert reader.shards == (0, 2)
    assert_reads_back(reader, written)
    with pytest.raises(StoreError, match="different spec"):
        create_store(uri, layout, SPEC | {"seed": 9}, storage_options=options)
    keys = boto3.client("s3", endpoint_url=s3_endpoint).list_objects_v2(Bucket="datasets")["Contents"]
    assert "runs/tiny.zarr/shard_done/c/2" in {k["Key"] for k in keys}
