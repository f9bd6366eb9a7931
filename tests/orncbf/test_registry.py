"""The checkpoint registry: publish, index, resolve — from a folder and from a real local HTTP server."""

import functools
import http.server
import json
import subprocess
import sys
import threading
from dataclasses import replace

import pytest

from orncbf.checkpoints.fetch import fetch_checkpoint, pull_checkpoint
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.publish import publish
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.records import DatasetRecord
from orncbf.checkpoints.registry import INDEX, RegistryError, read_index, resolve_checkpoint_uri
from orncbf.checkpoints.write import write_checkpoint
from tests.orncbf.untrained_checkpoints import write_untrained_checkpoint


@pytest.fixture
def checkpoints(tmp_path):
    made = []
    for seed in (0, 1):
        made.append(write_untrained_checkpoint(tmp_path / f"ckpt{seed}", seed=seed))
    return made


def test_publish_indexes_name_version_dataset_metrics_and_hashes(checkpoints, tmp_path):
    registry = tmp_path / "registry"
    first = publish(checkpoints[0], registry, "dubins-orn", "1")
    publish(checkpoints[1], registry, "dubins-orn", "2")
    publish(checkpoints[0], registry, "other", "1")
    index = json.loads((registry / INDEX).read_text())
    assert [(e["name"], e["version"]) for e in index["checkpoints"]] == [
        ("dubins-orn", "1"),
        ("dubins-orn", "2"),
        ("other", "1"),
    ]
    _, manifest, _ = read_manifest(checkpoints[0])
    assert first["manifest_sha256"] == manifest.manifest_sha256
    assert first["sha256"] == {name: listed.sha256 for name, listed in manifest.files.items()}
    assert set(first) >= {"name", "version", "path", "created", "dataset", "metrics", "sha256"}
    assert first["dataset"] == {"store": None, "spec_hash": None}  # an untrained checkpoint names no store
    read_manifest(registry / "dubins-orn" / "1")  # a verbatim, verifiable copy
    # republishing a version replaces its entry instead of duplicating it
    publish(checkpoints[1], registry, "other", "1")
    assert len(read_index(str(registry))["checkpoints"]) == 3


def test_an_entry_records_the_store_the_checkpoint_was_trained_on(checkpoints, tmp_path):
    source = load_checkpoint(checkpoints[0])
    trained_on = DatasetRecord("s3://stores/dubins-100.zarr", "0123abcd", samples=64)
    trained = write_checkpoint(tmp_path / "trained", source.model, replace(source.manifest, dataset=trained_on))
    registry = tmp_path / "registry"
    entry = publish(trained, registry, "dubins-orn", "1")
    stored = {"store": "s3://stores/dubins-100.zarr", "spec_hash": "0123abcd"}
    assert entry["dataset"] == stored
    [indexed] = read_index(str(registry))["checkpoints"]
    assert indexed["dataset"] == stored


def test_references_resolve_to_the_named_or_newest_checkpoint(checkpoints, tmp_path):
    registry = tmp_path / "registry"
    publish(checkpoints[0], registry, "a", "1")
    publish(checkpoints[1], registry, "a", "2")
    assert resolve_checkpoint_uri(f"{registry}#a@1") == f"{registry}/a/1"
    assert resolve_checkpoint_uri(f"{registry}#a").endswith(("/a/1", "/a/2"))
    assert resolve_checkpoint_uri(str(checkpoints[0])) == str(checkpoints[0])  # a checkpoint is itself
    with pytest.raises(RegistryError, match="no checkpoint 'a@3' in the registry; it has"):
        resolve_checkpoint_uri(f"{registry}#a@3")
    with pytest.raises(RegistryError, match="must be 1-128 letters"):
        publish(checkpoints[0], registry, "../escape", "1")


def test_a_tampered_index_is_refused(checkpoints, tmp_path):
    registry = tmp_path / "registry"
    publish(checkpoints[0], registry, "a", "1")
    index = json.loads((registry / INDEX).read_text())
    index["checkpoints"][0]["path"] = "../../etc"
    (registry / INDEX).write_text(json.dumps(index))
    with pytest.raises(RegistryError, match="must be '<name>/<version>'"):
        resolve_checkpoint_uri(str(registry))


@pytest.fixture
def http_registry(checkpoints, tmp_path):
    registry = tmp_path / "served"
    publish(checkpoints[0], registry, "ci", "1")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(registry))
    handler.log_message = lambda *args: None  # type: ignore[method-assign]
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_pull_and_fetch_from_a_registry_served_over_http(http_registry, checkpoints, tmp_path):
    pulled = pull_checkpoint(f"{http_registry}#ci@1", tmp_path / "pulled", allow_http=True)
    assert read_manifest(pulled)[1].manifest_sha256 == read_manifest(checkpoints[0])[1].manifest_sha256
    fetched = fetch_checkpoint(http_registry, tmp_path / "cache", allow_http=True)  # the newest entry
    load_checkpoint(fetched)


def test_cli_publish_list_and_pull(checkpoints, tmp_path):
    def orncbf(*args):
        return subprocess.run([sys.executable, "-m", "orncbf_cli", *map(str, args)], capture_output=True, text=True)

    registry = tmp_path / "artifacts"
    done = orncbf("checkpoints", "publish", checkpoints[0], "--registry", registry, "--name", "smoke")
    assert done.returncode == 0, done.stderr
    listed = json.loads(orncbf("checkpoints", "list", registry).stdout)
    assert listed["checkpoints"][0]["name"] == "smoke"
    done = orncbf("checkpoints", "pull", f"{registry}#smoke", "--to", tmp_path / "here")
    assert done.returncode == 0, done.stderr
    bad = orncbf("checkpoints", "pull", f"{registry}#missing", "--to", tmp_path / "nowhere")
    assert bad.returncode == 2 and "no checkpoint 'missing'" in bad.stderr and "Traceback" not in bad.stderr
