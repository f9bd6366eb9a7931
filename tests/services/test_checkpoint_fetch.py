"""Checkpoints from a path, HTTP and S3 (moto on 127.0.0.1): `orncbf checkpoints pull` and `orncbf serve` verify
hashes, refuse names that would escape the target directory, and fail with one line and exit code 2."""

import functools
import hashlib
import json
import shutil
import subprocess
import threading
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import httpx
import pytest

from orncbf.checkpoints.fetch import pull_checkpoint
from orncbf.checkpoints.format import CheckpointError
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.read import read_manifest
from orncbf_cli.main import main
from tests.services.servers import REPOSITORY, ServerProcess, orncbf_command

BUCKET = "checkpoints"
AWS = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing", "AWS_DEFAULT_REGION": "us-east-1"}


def rehash(manifest):
    """The manifest's own hash, as `orncbf.checkpoints.manifest` computes it: a crafted manifest that passes it."""
    body = {k: v for k, v in manifest.items() if k != "manifest_sha256"}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()
    return {**body, "manifest_sha256": hashlib.sha256(canonical).hexdigest()}


def craft(checkpoint, directory, extra_name, content=b"pwned\n"):
    """A copy of `checkpoint` whose (self-consistent) manifest also lists `extra_name`."""
    shutil.copytree(checkpoint, directory)
    manifest = json.loads((directory / "manifest.json").read_text())
    manifest["files"][extra_name] = {"sha256": hashlib.sha256(content).hexdigest(), "bytes": len(content)}
    (directory / "manifest.json").write_text(json.dumps(rehash(manifest)))
    return directory


def same_files(a, b):
    return sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir()) and all(
        (a / p.name).read_bytes() == (b / p.name).read_bytes() for p in a.iterdir()
    )


def cli(*args):
    """`orncbf ...` as a user runs it, in a subprocess."""
    return subprocess.run(orncbf_command(*args), cwd=REPOSITORY, capture_output=True, text=True, timeout=120)


def cli_in_process(capsys, *args):
    """The same entry point called in this process (torch is already imported): (exit code, stdout, stderr)."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def http_root(tmp_path_factory, checkpoint):
    root = tmp_path_factory.mktemp("www")
    shutil.copytree(checkpoint, root / "runs" / "best")

    class Quiet(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(root)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield root, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def s3(checkpoint):
    # The dev extra always installs moto[server] (and boto3 with it): a missing one is an error, not a skip.
    import boto3
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    endpoint = f"http://{host}:{port}"
    client = boto3.client("s3", endpoint_url=endpoint, **{k.lower(): v for k, v in AWS.items() if "KEY" in k})
    client.create_bucket(Bucket=BUCKET)
    for path in checkpoint.iterdir():
        client.upload_file(str(path), BUCKET, f"runs/best/{path.name}")
    yield endpoint
    server.stop()


def test_pull_from_a_path_copies_and_verifies(checkpoint, tmp_path):
    target = pull_checkpoint(str(checkpoint), tmp_path / "copy")
    assert same_files(checkpoint, target) and load_checkpoint(target).manifest.untrained is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy"]  # no staging directory left behind


def test_pull_over_http(http_root, checkpoint, tmp_path):
    _, url = http_root
    target = pull_checkpoint(f"{url}/runs/best", tmp_path / "from-http", allow_http=True)
    assert same_files(checkpoint, target)
    with pytest.raises(CheckpointError, match="missing"):
        pull_checkpoint(f"{url}/runs/none", tmp_path / "nothing", allow_http=True)
    assert not (tmp_path / "nothing").exists()


def test_pull_from_s3(s3, checkpoint, tmp_path):
    options = {"endpoint_url": s3, "key": AWS["AWS_ACCESS_KEY_ID"], "secret": AWS["AWS_SECRET_ACCESS_KEY"]}
    target = pull_checkpoint(f"s3://{BUCKET}/runs/best", tmp_path / "from-s3", storage_options=options)
    assert same_files(checkpoint, target)


@pytest.mark.parametrize("name", ["../evil", "../../evil", "/tmp/evil", "sub/evil", "a\\evil", "..", "manifest.json"])
def test_names_that_would_escape_the_directory_are_refused_before_any_write(checkpoint, tmp_path, name):
    source = craft(checkpoint, tmp_path / "source" / "ckpt", name)
    (tmp_path / "source" / "evil").write_bytes(b"pwned\n")  # what "../evil" would fetch
    inside = tmp_path / "target" / "inside"
    with pytest.raises(CheckpointError, match="refused"):
        pull_checkpoint(str(source), inside / "ckpt")
    assert not (tmp_path / "target").exists()  # nothing written anywhere, no staging directory
    with pytest.raises(CheckpointError, match="refused"):
        read_manifest(source)  # serving it in place is refused the same way


def test_altered_or_truncated_files_are_refused(checkpoint, tmp_path):
    altered = tmp_path / "altered"
    shutil.copytree(checkpoint, altered)
    weights = bytearray((altered / "weights.safetensors").read_bytes())
    weights[-1] ^= 0xFF
    (altered / "weights.safetensors").write_bytes(bytes(weights))
    with pytest.raises(CheckpointError, match="sha256"):
        pull_checkpoint(str(altered), tmp_path / "a")
    (altered / "weights.safetensors").write_bytes(bytes(weights[:-10]))
    with pytest.raises(CheckpointError, match="truncated"):
        pull_checkpoint(str(altered), tmp_path / "b")
    edited = tmp_path / "edited"
    shutil.copytree(checkpoint, edited)
    manifest = json.loads((edited / "manifest.json").read_text())
    manifest["variant"] = "on"  # without rehashing
    (edited / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(CheckpointError, match="manifest_sha256"):
        pull_checkpoint(str(edited), tmp_path / "c")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["altered", "edited"]


def test_pull_refuses_a_non_empty_target(checkpoint, tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    with pytest.raises(CheckpointError, match="not an empty directory"):
        pull_checkpoint(str(checkpoint), tmp_path / "full")
    assert (tmp_path / "full" / "keep.txt").read_text() == "mine"
    (tmp_path / "empty").mkdir()
    assert same_files(checkpoint, pull_checkpoint(str(checkpoint), tmp_path / "empty"))


def test_cli_pull_prints_the_verified_checkpoint_and_fails_in_one_line(http_root, checkpoint, tmp_path, capsys):
    _, url = http_root
    done = cli("checkpoints", "pull", f"{url}/runs/best", "--to", tmp_path / "pulled", "--allow-http")
    assert done.returncode == 0, done.stderr
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    assert manifest["manifest_sha256"][:12] in done.stdout and "verified" in done.stdout
    crafted = craft(checkpoint, tmp_path / "crafted", "../evil")
    code, _, stderr = cli_in_process(capsys, "checkpoints", "pull", crafted, "--to", tmp_path / "out")
    assert code == 2 and stderr.count("\n") == 1 and "'../evil'" in stderr
    assert not (tmp_path / "out").exists() and not (tmp_path / "evil").exists()


def test_serve_refuses_bad_checkpoints_with_one_line(checkpoint, tmp_path, capsys):
    code, _, stderr = cli_in_process(capsys, "serve", "--checkpoint", tmp_path / "nothing-here", "--port", "1")
    assert code == 2 and stderr.count("\n") == 1 and "no checkpoint" in stderr
    imported = tmp_path / "imported"
    shutil.copytree(checkpoint, imported)
    manifest = json.loads((imported / "manifest.json").read_text())
    manifest["dynamics"] = {"name": "os:system", "parameters": {}}  # naming code to import is refused
    (imported / "manifest.json").write_text(json.dumps(rehash(manifest)))
    code, _, stderr = cli_in_process(capsys, "serve", "--checkpoint", imported, "--port", "1")
    assert code == 2 and "import path" in stderr and stderr.count("\n") == 1
    code, _, stderr = cli_in_process(capsys, "serve", "--checkpoint", checkpoint, "--port", "70000")
    assert code == 2 and "--port" in stderr
    assert cli("serve", "--checkpoint", tmp_path / "nothing-here").returncode == 2  # and as a process


def test_serve_loads_remote_checkpoints(http_root, s3, checkpoint, tmp_path):
    remote = {
        "http": (f"{http_root[1]}/runs/best", {"ORNCBF_ALLOW_HTTP": "true"}),
        "s3": (f"s3://{BUCKET}/runs/best", {**AWS, "AWS_ENDPOINT_URL": s3}),
    }
    servers = {
        source: ServerProcess(uri, {**env, "ORNCBF_CHECKPOINT_CACHE": str(tmp_path / source)})
        for source, (uri, env) in remote.items()
    }
    expected = json.loads((checkpoint / "manifest.json").read_text())["manifest_sha256"]
    try:
        for source, server in servers.items():
            info = httpx.get(f"{server.wait_ready().url}/v1/model").json()
            assert info["checkpoint"]["id"] == expected, source
            (downloaded,) = (tmp_path / source).iterdir()
            assert same_files(checkpoint, downloaded)
    finally:
        for server in servers.values():
            server.stop()
