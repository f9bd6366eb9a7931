"""The typed checkpoint manifest: the JSON round trip, an old-style manifest on disk loads, every
malformed field is refused by name, unknown keys survive a rewrite, and the package's imports
form no cycle (the torch-free parts import without torch)."""

import ast
import copy
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch

from orncbf.checkpoints.format import MANIFEST, WEIGHTS, CheckpointError, json_bytes, sha256
from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.manifest import CheckpointManifest, manifest_sha256, parse_manifest
from orncbf.checkpoints.margin import MarginSamples, SafetyMargin
from orncbf.checkpoints.read import read_manifest
from orncbf.checkpoints.records import ManifestError
from orncbf.checkpoints.weights import tensor_bytes
from orncbf.checkpoints.write import update_manifest
from orncbf.model import CBFModel, HyperNetworkConfig, ModelConfig
from tests.orncbf.untrained_checkpoints import untrained_geometry, write_untrained_checkpoint

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "orncbf" / "checkpoints"
SMALL = HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=16)
GEOMETRY = untrained_geometry(costmap_shape=(12, 12), resolution=0.25, patch=(4, 4))
MARGIN = SafetyMargin(
    delta=0.05, epsilon=0.01, confidence=0.95, nodes=600, false_safe=0, upper_bound=0.005, costmaps=3,
    samples=MarginSamples(store="/stores/x", spec_hash="abc", split="val", observations=24),
)  # fmt: skip


@pytest.fixture
def written(tmp_path):
    return write_untrained_checkpoint(tmp_path / "ckpt", geometry=GEOMETRY, hidden=(8,), hyper=SMALL)


def old_style_checkpoint(directory: Path) -> dict:
    """A trained checkpoint as the v1 trainer wrote it before calibration existed (no `margin`),
    its manifest spelt out key by key, with real weights."""
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", GEOMETRY.main_network_spec(hidden=(8,)), SMALL))
    weights = tensor_bytes(model.state_dict())
    manifest = {
        "format": "orncbf.checkpoint/v1",
        "model": model.config.to_dict(),
        "variant": "orn",
        "dynamics": {"name": "dubins_car", "parameters": {"speed": 0.5, "max_turn_rate": 1.0}},
        "grid": {
            "state_names": ["px", "py", "theta"],
            "periodic": [False, False, True],
            "patch_shape": [4, 4, 9],
            "patch_coordinates": [list(c) for c in GEOMETRY.patch_coordinates],
        },
        "observation": {"shape": [12, 12], "resolution": 0.25, "origin": [-1.5, -1.5], "convention": "robot-centred"},
        "sdf": {"function": "orncbf.sdf.signed_distance", "interpolation_margin_cells": 0.5},
        "dataset": {
            "uri": "/stores/dubins.zarr",
            "spec_hash": "sha256:feed",
            "samples": 48,
            "train_samples": 32,
            "validation_samples": 16,
            "split": {"by": "source_index", "val_fraction": 0.34, "seed": 0},
        },
        "train_spec": {"name": "dubins", "epochs": 2, "seed": 0},
        "epoch": 1,
        "metrics": {"epoch": 1, "val_loss": 0.25, "train_loss": 0.5},
        "package_versions": {"python": "3.11.2", "torch": "2.3.0"},
        "created": "2025-01-31T12:00:00+00:00",
        "files": {WEIGHTS: {"sha256": sha256(weights), "bytes": len(weights)}},
    }
    manifest["manifest_sha256"] = manifest_sha256(manifest)
    directory.mkdir()
    (directory / WEIGHTS).write_bytes(weights)
    (directory / MANIFEST).write_bytes(json_bytes(manifest))
    return manifest


def test_the_typed_manifest_is_the_json_on_disk(written):
    on_disk = json.loads((written / MANIFEST).read_text())
    _, manifest, _ = read_manifest(written)
    assert manifest.to_dict() == on_disk
    assert CheckpointManifest.from_dict(manifest.to_dict()) == manifest
    assert manifest.manifest_sha256 == manifest_sha256(on_disk)
    assert manifest.geometry == GEOMETRY.record() and manifest.untrained and manifest.dataset is None


def test_an_old_style_manifest_without_a_margin_still_loads(tmp_path):
    old = old_style_checkpoint(tmp_path / "old")
    checkpoint = load_checkpoint(tmp_path / "old")
    manifest = checkpoint.manifest
    assert manifest.margin is None and manifest.delta == 0.0 and not manifest.untrained
    assert manifest.to_dict() == old  # nothing added, nothing lost
    assert manifest.dataset is not None and manifest.dataset.uri == "/stores/dubins.zarr"
    assert manifest.dataset.split is not None and manifest.dataset.split.val_fraction == 0.34
    assert manifest.geometry.observation.origin == (-1.5, -1.5) and manifest.epoch == 1
    update_manifest(tmp_path / "old", margin=MARGIN)  # calibrating it later adds the margin, keeps the rest
    calibrated = read_manifest(tmp_path / "old")[1]
    assert calibrated.margin == MARGIN and calibrated.delta == 0.05
    assert {k: v for k, v in calibrated.to_dict().items() if k not in ("margin", "manifest_sha256")} == {
        k: v for k, v in old.items() if k != "manifest_sha256"
    }


def test_a_manifest_without_an_origin_takes_the_robot_centred_one(tmp_path):
    old = old_style_checkpoint(tmp_path / "old")
    del old["observation"]["origin"]
    assert CheckpointManifest.from_dict(old).geometry.observation.origin == (-1.5, -1.5)


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("format",), "orncbf.checkpoint/v0", "format 'orncbf.checkpoint/v0', expected 'orncbf.checkpoint/v1'"),
        (("model", "variant"), "both", "bad model arguments: variant must be one of"),
        (("variant",), "on", "variant = 'on' is not the model's variant 'orn'"),
        (("dynamics", "name"), 7, "dynamics.name = 7 must be a dynamics name"),
        (("grid", "periodic"), [False, True], r"grid.periodic = \[False, True\] must be a list of 3 booleans"),
        (("grid", "patch_shape"), [4, 4, 0], r"grid.patch_shape = \[4, 4, 0\] must be a list of 3 node counts"),
        (("observation", "shape"), [12], r"observation.shape = \[12\] must be \[nx, ny\]"),
        (("observation", "resolution"), -0.1, "observation.resolution = -0.1 must be > 0"),
        (("observation", "origin"), [0.0, "x"], r"observation.origin\[1\] = 'x' must be a finite number"),
        (("dataset", "uri"), None, "dataset.uri = None must be the store's URI"),
        (("dataset", "split", "seed"), 0.5, "dataset.split.seed = 0.5 must be an int"),
        (("epoch",), "1", "epoch = '1' must be an int >= 0"),
        (("metrics",), [0.25], r"metrics = \[0.25\] must be the epoch's metrics"),
        (("created",), None, "created = None must be the ISO 8601 time"),
        (("files", WEIGHTS, "sha256"), "abc", r"files\['weights.safetensors'\].sha256 = 'abc' must be 64 lowercase"),
        (("files", WEIGHTS, "bytes"), -1, r"files\['weights.safetensors'\].bytes = -1 must be an int >= 0"),
        (("files",), {}, "files must list 'weights.safetensors'"),
        (("margin",), {"delta": 0.1}, "bad margin"),
    ],
)
def test_a_malformed_field_is_refused_by_name(tmp_path, path, value, message):
    record = copy.deepcopy(old_style_checkpoint(tmp_path / "old"))
    place = record
    for key in path[:-1]:
        place = place[key]
    place[path[-1]] = value
    with pytest.raises(CheckpointError, match=message) as refused:
        CheckpointManifest.from_dict(record, "runs/x/manifest.json")
    assert str(refused.value).startswith("runs/x/manifest.json: ") and "\n" not in str(refused.value)
    if path != ("format",):
        assert isinstance(refused.value, ManifestError)


def test_parse_manifest_checks_json_format_and_hash_before_the_fields(tmp_path):
    record = old_style_checkpoint(tmp_path / "old")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        parse_manifest(b"{", "m.json")
    with pytest.raises(CheckpointError, match="format 'list', expected"):
        parse_manifest(b"[]", "m.json")
    edited = {**record, "epoch": "not an int"}  # malformed, but first of all edited
    with pytest.raises(CheckpointError, match="do not match manifest_sha256"):
        parse_manifest(json.dumps(edited).encode(), "m.json")
    assert parse_manifest(json.dumps(record).encode(), "m.json").to_dict() == record


def test_keys_a_newer_writer_added_survive_a_rewrite(tmp_path):
    record = old_style_checkpoint(tmp_path / "old")
    record["provenance"] = {"git": "abc123"}  # a key this version does not know
    record["manifest_sha256"] = manifest_sha256(record)
    (tmp_path / "old" / MANIFEST).write_bytes(json_bytes(record))
    assert read_manifest(tmp_path / "old")[1].extra == {"provenance": {"git": "abc123"}}
    update_manifest(tmp_path / "old", margin=MARGIN)
    assert json.loads((tmp_path / "old" / MANIFEST).read_text())["provenance"] == {"git": "abc123"}


def checkpoint_imports() -> dict[str, set[str]]:
    """{module: the orncbf.checkpoints modules it imports (anywhere in it, lazily too)}."""
    graph = {}
    for path in PACKAGE.glob("*.py"):
        imported = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                if node.module == "orncbf.checkpoints":
                    imported |= {alias.name for alias in node.names}
                elif node.module.startswith("orncbf.checkpoints."):
                    imported.add(node.module.rsplit(".", 1)[1])
            elif isinstance(node, ast.Import):
                imported |= {a.name.rsplit(".", 1)[1] for a in node.names if a.name.startswith("orncbf.checkpoints.")}
        graph[path.stem] = imported - {"__init__"}
    return graph


def test_the_checkpoint_modules_import_each_other_without_a_cycle():
    graph = checkpoint_imports()
    assert graph["__init__"] == set()  # the package imports nothing: importing a part loads only that part
    assert "registry" in graph["fetch"] and "fetch" not in graph["registry"]  # the old cycle, gone
    done: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        assert module not in path, f"import cycle: {' -> '.join((*path, module))}"
        if module not in done:
            for imported in sorted(graph[module]):
                visit(imported, (*path, module))
            done.add(module)

    for module in sorted(graph):
        visit(module, ())


def test_the_records_the_registry_and_the_remote_source_import_without_torch():
    script = textwrap.dedent(
        """
        import importlib.abc
        import sys

        class Blocker(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name.partition(".")[0] in {"torch", "safetensors"}:
                    raise ImportError(f"{name} is blocked")
                return None

        sys.meta_path.insert(0, Blocker())
        import orncbf.checkpoints.records, orncbf.checkpoints.registry, orncbf.checkpoints.source  # noqa: E401
        import orncbf.checkpoints.trust, orncbf.checkpoints.cache  # noqa: E401
        print("ok")
        """
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
