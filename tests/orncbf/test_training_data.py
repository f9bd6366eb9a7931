"""Training data from the store: the split by source costmap, seeded order, worker shares that
add up to what one process sees, the store's geometry, and the gradient scaling DDP relies on."""

import numpy as np
import pytest
import torch

from orncbf.losses import make_loss
from orncbf.model import CBFModel, HyperNetworkConfig, ModelConfig
from orncbf.store import DatasetReader
from orncbf.training.batches import BatchError, BatchSource, epoch_order, global_batches, split_positions
from orncbf.training.geometry import DatasetGeometry
from orncbf.training.loop import loss_scale
from tests.orncbf.training_stores import cached_training_store


@pytest.fixture(scope="module")
def reader():
    return DatasetReader(cached_training_store())


@pytest.fixture(scope="module")
def geometry(reader):
    return DatasetGeometry.from_reader(reader)


@pytest.mark.parametrize(("val_fraction", "seed"), [(0.34, 0), (0.5, 1), (0.2, 7)])
def test_the_split_never_shares_a_source_costmap(reader, val_fraction, seed):
    train, validation = split_positions(reader, val_fraction, seed)
    sources = reader.read(np.arange(len(reader)), fields=("source_index",))["source_index"]
    assert set(sources[train]).isdisjoint(sources[validation])
    assert sorted([*train, *validation]) == list(range(len(reader)))
    # every augmented copy of a validation costmap is in validation
    assert len(validation) == 8 * len(set(sources[validation]))


def test_a_split_without_validation_costmaps_is_refused(reader):
    with pytest.raises(BatchError, match="gives 48 training and 0 validation samples"):
        split_positions(reader, 0.05, 0)  # round(0.05 · 6) = 0 costmaps


def test_the_epoch_order_is_a_seeded_permutation():
    positions = np.arange(100)
    first = epoch_order(positions, seed=3, epoch=0)
    assert sorted(first) == list(positions)
    np.testing.assert_array_equal(first, epoch_order(positions, seed=3, epoch=0))
    assert not np.array_equal(first, epoch_order(positions, seed=3, epoch=1))
    assert not np.array_equal(first, epoch_order(positions, seed=4, epoch=0))


def test_global_batches_drop_only_a_last_batch_too_small_for_every_worker():
    order = np.arange(17)
    assert [len(b) for b in global_batches(order, 8, 1)] == [8, 8, 1]
    assert [len(b) for b in global_batches(order, 8, 2)] == [8, 8]
    assert [len(b) for b in global_batches(np.arange(18), 8, 2)] == [8, 8, 2]


def test_the_geometry_is_the_store_s(reader, geometry):
    assert geometry.resolution == pytest.approx(reader.spec["costmaps"]["resolution"])
    assert geometry.origin == pytest.approx((-0.8, -0.8))
    np.testing.assert_array_equal(geometry.patch_states(), reader.patch_states().reshape(-1, 3).astype(np.float32))
    lower, upper = geometry.state_bounds()
    assert upper[2] - lower[2] == pytest.approx(2 * np.pi)  # θ spans its whole period


@pytest.mark.parametrize("points_per_sample", [None, 50])
def test_two_workers_see_exactly_what_one_process_sees(reader, geometry, points_per_sample):
    train, _ = split_positions(reader, 0.34, 0)
    single = BatchSource(reader, geometry, 0, 1, points_per_sample)
    workers = [BatchSource(reader, geometry, rank, 2, points_per_sample) for rank in (0, 1)]
    steps = single.training_epoch(train, 8, seed=0, epoch=2)
    assert [s.positions.tolist() for s in steps] == [
        s.positions.tolist() for s in workers[0].training_epoch(train, 8, 0, 2)
    ]
    for step in steps:
        whole = single.load_training(step)
        shares = [w.load_training(step) for w in workers]
        for rank, share in enumerate(shares):
            np.testing.assert_array_equal(share.positions, whole.positions[rank::2])
            assert torch.equal(share.states, whole.states[rank::2])
            assert torch.equal(share.value, whole.value[rank::2])
            assert torch.equal(share.sdf, whole.sdf[rank::2])
            assert share.global_points == whole.global_points
    if points_per_sample is not None:
        batch = single.load_training(steps[0])
        assert batch.states.shape == (8, 50, 3)
        # the subset's values are V at exactly those states (the states are patch nodes)
        full = torch.from_numpy(reader.read(batch.positions[:1], fields=("value",))["value"]).reshape(-1)
        nodes = torch.from_numpy(geometry.patch_states())
        index = [int(torch.nonzero((nodes == s).all(dim=1))[0]) for s in batch.states[0]]
        assert torch.equal(batch.value[0], full[index])


def test_validation_shares_partition_the_validation_samples(reader, geometry):
    _, validation = split_positions(reader, 0.34, 0)
    seen = [
        p
        for rank in (0, 1)
        for b in BatchSource(reader, geometry, rank, 2).validation(validation, 3)
        for p in b.positions
    ]
    assert sorted(seen) == sorted(validation.tolist())


def test_worker_losses_scaled_by_loss_scale_give_the_single_process_gradient(reader, geometry):
    """DDP averages gradients over W workers; with `loss_scale` that average is the full batch's gradient."""
    train, _ = split_positions(reader, 0.34, 0)
    config = ModelConfig(
        "orn", geometry.main_network_spec(), HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=16)
    )
    torch.manual_seed(0)
    model = CBFModel(config).double()
    loss = make_loss("rwmse")
    origin = torch.tensor(geometry.origin)
    single = BatchSource(reader, geometry, 0, 1, points_per_sample=30)
    step = single.training_epoch(train, 7, seed=0, epoch=0)[0]  # 7 samples: shares of 4 and 3

    def gradient(batch, world_size):
        model.zero_grad()
        h = model(batch.sdf.double(), batch.states.double(), origin, geometry.resolution)
        (loss(h, batch.value.double()) * loss_scale(batch, world_size)).backward()
        return torch.cat([p.grad.reshape(-1) for p in model.parameters()])

    whole = gradient(single.load_training(step), 1)
    shares = [gradient(BatchSource(reader, geometry, r, 2, 30).load_training(step), 2) for r in (0, 1)]
    torch.testing.assert_close((shares[0] + shares[1]) / 2, whole, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("read", ["per batch", "held"])
def test_non_finite_targets_are_refused_by_position(tmp_path, read):
    from tests.orncbf.training_stores import write_training_store

    uri = write_training_store(tmp_path / "store", num_costmaps=2, augment=False, shard_costmaps=1)
    import zarr

    values = zarr.open_array(f"{uri}/value", mode="r+")
    values[1, 0, 0, 0] = np.nan
    reader = DatasetReader(uri)
    source = BatchSource(reader, DatasetGeometry.from_reader(reader))
    with pytest.raises(BatchError, match=r"positions \[1\] have non-finite value values"):
        if read == "held":  # holding checks the samples as a per-batch read does
            source.hold(np.array([0, 1]), budget_bytes=2**30)
        next(iter(source.validation(np.array([0, 1]), 2)))


def test_prefetch_keeps_order_hands_errors_over_and_stops_when_abandoned():
    import threading

    from orncbf.training.batches import prefetch

    assert list(prefetch(iter(range(7)), depth=2)) == list(range(7))

    def failing():
        yield 1
        raise BatchError("store unreachable")

    with pytest.raises(BatchError, match="store unreachable"):
        list(prefetch(failing()))
    stream = prefetch(iter(range(1000)), depth=1)
    assert next(stream) == 0
    stream.close()  # the consumer stops early: the reading thread must end
    assert not any(t.name == "orncbf-prefetch" for t in threading.enumerate())


@pytest.mark.parametrize("points_per_sample", [None, 50])
def test_held_samples_give_the_store_s_batches_bit_for_bit(reader, geometry, points_per_sample):
    train, validation = split_positions(reader, 0.34, 0)
    from_store = BatchSource(reader, geometry, points_per_sample=points_per_sample)
    held = BatchSource(reader, geometry, points_per_sample=points_per_sample)
    assert held.hold(np.concatenate([train, validation]), budget_bytes=2**30)
    assert held.held is not None and held.held.nbytes > 0
    for step in held.training_epoch(train, 4, seed=3, epoch=1):
        a, b = from_store.load_training(step), held.load_training(step)
        for name in ("sdf", "states", "value"):
            assert torch.equal(getattr(a, name), getattr(b, name)), name
        assert a.global_points == b.global_points
    for a, b in zip(from_store.validation(validation, 3), held.validation(validation, 3), strict=True):
        assert torch.equal(a.sdf, b.sdf) and torch.equal(a.value, b.value)


def test_samples_over_the_budget_are_read_per_batch(reader, geometry):
    source = BatchSource(reader, geometry)
    positions = np.arange(len(reader))
    per_sample = sum(f.sample_bytes for f in reader.layout.fields if f.name in ("sdf", "value"))
    assert not source.hold(positions, budget_bytes=per_sample * len(positions) - 1)
    assert source.held is None
    assert source.hold(positions, budget_bytes=per_sample * len(positions))
    # a position outside what is held is still read, from the store
    partial = BatchSource(reader, geometry)
    assert partial.hold(positions[:4], budget_bytes=2**30)
    both = partial._read(positions[2:7])
    np.testing.assert_array_equal(both["value"], reader.read(positions[2:7], fields=("value",))["value"])
