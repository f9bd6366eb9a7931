"""Whose checkpoint is served: a registry entry's hashes are checked when it is resolved, a
checkpoint can be pinned by its id, plain http:// needs an opt-in, the fetch cache is private,
a failed fetch keeps the last verified copy and names a network failure as one, and stale
staging directories of killed writes are swept."""

import functools
import http.server
import os
import shutil
import stat
import threading

import pytest
import torch

from orncbf.checkpoints.fetch import fetch_checkpoint, pull_checkpoint
from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.publish import publish
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.registry import RegistryError, resolve_checkpoint_uri
from orncbf.checkpoints.write import write_checkpoint
from orncbf_cli.main import main
from tests.orncbf.untrained_checkpoints import write_untrained_checkpoint


def checkpoint_id(directory):
    return read_manifest(directory)[1].manifest_sha256


@pytest.fixture
def checkpoints(tmp_path):
    return [write_untrained_checkpoint(tmp_path / f"ckpt{seed}", seed=seed) for seed in (0, 1)]


class Site:
    """A real HTTP server on 127.0.0.1 serving `root`; `stop()` makes its port refuse connections."""

    def __init__(self, root):
        handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
        handler.log_message = lambda *args: None  # type: ignore[method-assign]
        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}"
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def stop(self):
        self.server.shutdown()
        self.server.server_close()


@pytest.fixture
def site(tmp_path, checkpoints):
    root = tmp_path / "www"
    shutil.copytree(checkpoints[0], root / "runs" / "best")
    served = Site(root)
    yield served, root
    served.stop()


# --- item 4: identity ------------------------------------------------------------------


def test_a_registry_entry_whose_files_were_replaced_is_refused(checkpoints, tmp_path):
    registry = tmp_path / "registry"
    publish(checkpoints[0], registry, "a", "1")
    entry = registry / "a" / "1"
    shutil.rmtree(entry)
    shutil.copytree(checkpoints[1], entry)  # a self-consistent checkpoint, but not the published one
    read_manifest(entry)  # on its own it verifies: only the registry's record can tell
    with pytest.raises(CheckpointError, match="registry entry a@1"):
        pull_checkpoint(f"{registry}#a@1", tmp_path / "pulled")
    assert not (tmp_path / "pulled").exists()
    with pytest.raises(CheckpointError, match="registry entry a@1"):
        fetch_checkpoint(f"{registry}#a", tmp_path / "cache")


def test_a_pin_selects_and_verifies_a_checkpoint(checkpoints, tmp_path):
    registry = tmp_path / "registry"
    publish(checkpoints[0], registry, "a", "1")
    publish(checkpoints[1], registry, "a", "2")
    first, second = checkpoint_id(checkpoints[0]), checkpoint_id(checkpoints[1])
    assert resolve_checkpoint_uri(f"{registry}#a@sha256:{first}") == f"{registry}/a/1"
    with pytest.raises(RegistryError, match="sha256:0000"):
        resolve_checkpoint_uri(f"{registry}#a@sha256:{'0' * 64}")
    pulled = pull_checkpoint(str(checkpoints[0]), tmp_path / "ok", expected_sha256=first)
    assert checkpoint_id(pulled) == first
    with pytest.raises(CheckpointError, match=f"pinned sha256:{second[:12]}"):
        pull_checkpoint(str(checkpoints[0]), tmp_path / "wrong", expected_sha256=second)
    assert not (tmp_path / "wrong").exists()
    with pytest.raises(CheckpointError, match="pinned"):
        fetch_checkpoint(str(checkpoints[0]), tmp_path / "cache", expected_sha256=second)  # local paths too
    with pytest.raises(CheckpointError, match="64 lowercase hex"):
        fetch_checkpoint(str(checkpoints[0]), tmp_path / "cache", expected_sha256="abc")


def test_cli_pull_and_serve_take_a_pin(checkpoints, tmp_path, capsys):
    wrong = checkpoint_id(checkpoints[1])
    code = main(["checkpoints", "pull", str(checkpoints[0]), "--to", str(tmp_path / "x"), "--sha256", wrong])
    assert code == 2 and "pinned" in capsys.readouterr().err
    code = main(["serve", "--checkpoint", str(checkpoints[0]), "--checkpoint-sha256", wrong, "--port", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "pinned" in err and err.count("\n") == 1


def test_plain_http_is_refused_unless_opted_in(site, checkpoints, tmp_path, capsys):
    served, _ = site
    with pytest.raises(CheckpointError, match="plain http:// is refused.*allow_http"):
        pull_checkpoint(f"{served.url}/runs/best", tmp_path / "pulled")
    assert not (tmp_path / "pulled").exists()
    with pytest.raises(CheckpointError, match="plain http://"):
        fetch_checkpoint(f"{served.url}/runs/best", tmp_path / "cache")
    pulled = pull_checkpoint(f"{served.url}/runs/best", tmp_path / "pulled", allow_http=True)
    assert checkpoint_id(pulled) == checkpoint_id(checkpoints[0])
    code = main(["checkpoints", "pull", f"{served.url}/runs/best", "--to", str(tmp_path / "cli")])
    assert code == 2 and "--allow-http" in capsys.readouterr().err
    assert main(["checkpoints", "pull", f"{served.url}/runs/best", "--to", str(tmp_path / "cli"), "--allow-http"]) == 0


def test_the_fetch_cache_is_a_private_directory(site, tmp_path):
    served, _ = site
    cache = tmp_path / "cache"
    fetched = fetch_checkpoint(f"{served.url}/runs/best", cache, allow_http=True)
    used = fetched.parent
    assert stat.S_IMODE(used.stat().st_mode) == 0o700 and used.stat().st_uid == os.getuid()
    shared = tmp_path / "shared"
    shared.mkdir(mode=0o777)
    os.chmod(shared, 0o777)  # e.g. a world-writable mount
    fetched = fetch_checkpoint(f"{served.url}/runs/best", shared, allow_http=True)
    assert fetched.parent == shared and stat.S_IMODE(shared.stat().st_mode) == 0o700  # ours: made private
    if os.getuid() == 0:  # a directory someone else owns: a private one of ours inside it
        foreign = tmp_path / "foreign"
        foreign.mkdir(mode=0o777)
        os.chmod(foreign, 0o777)
        os.chown(foreign, 12345, 12345)
        fetched = fetch_checkpoint(f"{served.url}/runs/best", foreign, allow_http=True)
        assert fetched.parent.parent == foreign and fetched.parent.stat().st_uid == 0
        assert stat.S_IMODE(fetched.parent.stat().st_mode) == 0o700


def test_the_default_cache_is_not_a_predictable_temporary_path(monkeypatch):
    import tempfile

    from services.model_server.settings import ServerSettings

    monkeypatch.delenv("ORNCBF_CHECKPOINT_CACHE", raising=False)
    default = ServerSettings().checkpoint_cache
    assert not str(default).startswith(tempfile.gettempdir())


# --- item 10: a failed fetch keeps the cached copy ---------------------------------------


def test_a_failed_fetch_keeps_the_last_verified_copy_and_names_the_network_error(site, tmp_path):
    served, root = site
    uri = f"{served.url}/runs/best"
    cached = fetch_checkpoint(uri, tmp_path / "cache", allow_http=True)
    good = checkpoint_id(cached)
    weights = root / "runs" / "best" / "weights.safetensors"
    weights.write_bytes(weights.read_bytes()[:-8])  # the remote copy is now damaged
    with pytest.raises(CheckpointError, match="truncated.*last verified copy"):
        fetch_checkpoint(uri, tmp_path / "cache", allow_http=True)
    assert checkpoint_id(cached) == good
    served.stop()
    with pytest.raises(CheckpointError, match="cannot connect") as refused:
        fetch_checkpoint(uri, tmp_path / "cache", allow_http=True)
    assert "missing" not in str(refused.value)
    assert checkpoint_id(cached) == good
    assert sorted(p.name for p in cached.parent.iterdir()) == [cached.name]  # no staging left behind


def test_a_refused_registry_connection_is_named_as_such(tmp_path):
    with pytest.raises(CheckpointError, match="cannot connect"):
        pull_checkpoint("http://127.0.0.1:9/registry#a", tmp_path / "x", allow_http=True)


# --- item 12: stale staging directories ----------------------------------------------------


def test_writes_and_fetches_sweep_stale_staging_directories(checkpoints, tmp_path, site):
    run = tmp_path / "run"
    run.mkdir()
    stale = run / ".last.tmp-deadbeef"
    stale.mkdir()
    (stale / "weights.safetensors").write_bytes(b"\0" * 4096)  # what a killed write leaves
    other = run / ".best.tmp-deadbeef"
    other.mkdir()
    source = load_checkpoint(checkpoints[0])
    with torch.no_grad():
        write_checkpoint(run / "last", source.model, source.manifest)
    assert sorted(p.name for p in run.iterdir()) == [".best.tmp-deadbeef", "last"]  # only last's staging
    served, _ = site
    cached = fetch_checkpoint(f"{served.url}/runs/best", tmp_path / "cache", allow_http=True)
    leftover = cached.parent / f".{cached.name}.partial-deadbeef"
    leftover.mkdir()
    fetch_checkpoint(f"{served.url}/runs/best", tmp_path / "cache", allow_http=True)
    assert not leftover.exists()


def test_the_default_cache_follows_the_xdg_cache_home_resolved_at_the_server_s_edge(monkeypatch, tmp_path):
    from services.model_server.settings import ServerSettings

    monkeypatch.delenv("ORNCBF_CHECKPOINT_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert ServerSettings().checkpoint_cache == tmp_path / "xdg" / "orncbf" / "checkpoints"
    monkeypatch.setenv("ORNCBF_CHECKPOINT_CACHE", str(tmp_path / "mine"))
    assert ServerSettings().checkpoint_cache == tmp_path / "mine"
