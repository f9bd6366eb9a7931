"""A registry published from trained checkpoints (a tiny real store, one epoch each): every entry
records the store it was trained on, and a name without @version resolves to the newest version."""

import json

import pytest

from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.publish import publish
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.registry import INDEX, read_index, resolve_checkpoint_uri
from orncbf.store import DatasetReader
from orncbf.training import fit
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec


@pytest.fixture(scope="module")
def reader() -> DatasetReader:
    return DatasetReader(cached_training_store())


@pytest.fixture(scope="module")
def trained(reader, tmp_path_factory) -> list:
    """Two trained checkpoints of the same store, the second trained after the first."""
    return [
        fit(parse_train_spec(tiny_spec(epochs=1, seed=seed)), reader, tmp_path_factory.mktemp(f"run{seed}"),
            progress=False).last
        for seed in (0, 1)
    ]  # fmt: skip


def test_entries_record_the_store_and_spec_hash_the_checkpoint_was_trained_on(reader, trained, tmp_path):
    registry = tmp_path / "registry"
    entry = publish(trained[0], registry, "dubins-orn", "1")
    stored = {"store": reader.uri, "spec_hash": reader.attributes["spec_hash"]}
    assert reader.uri and reader.attributes["spec_hash"]  # a real record, not two empty values
    assert entry["dataset"] == stored
    [indexed] = json.loads((registry / INDEX).read_text())["checkpoints"]
    assert indexed["dataset"] == stored
    assert indexed["metrics"] == read_manifest(trained[0])[1].metrics and indexed["metrics"]["epoch"] == 0


def test_a_name_without_version_resolves_to_the_newest(trained, tmp_path):
    registry = tmp_path / "registry"
    publish(trained[0], registry, "dubins-orn", "1")
    publish(trained[1], registry, "dubins-orn", "2")
    created = [e["created"] for e in read_index(str(registry))["checkpoints"]]
    assert created[0] <= created[1]  # version 2 is the newer (the same second at worst)
    newest = f"{registry}/dubins-orn/2"
    assert resolve_checkpoint_uri(f"{registry}#dubins-orn") == newest
    assert resolve_checkpoint_uri(str(registry)) == newest
    assert resolve_checkpoint_uri(f"{registry}#dubins-orn@1") == f"{registry}/dubins-orn/1"
    loaded = load_checkpoint(resolve_checkpoint_uri(f"{registry}#dubins-orn"))
    assert loaded.manifest.manifest_sha256 == read_manifest(trained[1])[1].manifest_sha256
    assert loaded.manifest.train_spec is not None and loaded.manifest.train_spec["seed"] == 1
