"""A `files` costmap source in a job spec: every bad file at once, `whole` sizes checked, paths relative
to the spec, crop poses uniform per m² across maps of different resolutions."""

import json

import numpy as np
import pytest
import yaml

from orncbf.costmaps import CostmapSampler
from orncbf_cli.main import main
from pipelines.datagen.validation import load_spec
from schemas.costmaps import FilesSource
from schemas.datagen import JobSpecError


def write_spec(folder, costmaps: dict, name: str = "spec.yaml"):
    spec = {
        "name": "files",
        "dynamics": {"name": "dubins_car"},
        "grid": {"shape": [20, 20, 8], "patch": [4, 4]},
        "costmaps": {"source": "files", "size_m": 2.0, "resolution": 0.1, **costmaps},
    }
    path = folder / name
    path.write_text(yaml.safe_dump(spec))
    return path


def test_every_bad_map_file_is_reported_at_once(tmp_path):
    (tmp_path / "junk.npy").write_text("not numpy")
    np.save(tmp_path / "good.npy", np.zeros((40, 40), dtype=bool))
    spec = write_spec(tmp_path, {"count": 3, "paths": ["missing.npy", "junk.npy", "good.npy", "gone.yaml"]})
    with pytest.raises(JobSpecError) as refused:
        load_spec(spec)
    problems = refused.value.problems
    assert len(problems) == 3
    assert problems[0].startswith("costmaps.paths[0]: ") and "missing.npy: no such file" in problems[0]
    assert problems[1].startswith("costmaps.paths[1]: ") and "junk.npy: not a readable .npy array" in problems[1]
    assert problems[2].startswith("costmaps.paths[3]: ") and "gone.yaml: no such file" in problems[2]


def test_relative_paths_are_read_from_the_spec_folder(tmp_path, monkeypatch):
    (tmp_path / "maps").mkdir()
    np.save(tmp_path / "maps" / "floor.npy", np.zeros((40, 40), dtype=bool))
    spec = write_spec(tmp_path, {"count": 2, "paths": ["maps/floor.npy"]})
    monkeypatch.chdir(tmp_path / "maps")  # not where the spec is
    loaded = load_spec(spec)
    assert loaded.costmaps.paths == (str(tmp_path / "maps" / "floor.npy"),)


def test_check_reports_whole_files_of_the_wrong_size(tmp_path, capsys):
    np.save(tmp_path / "right.npy", np.zeros((20, 20), dtype=bool))  # 2 m at 0.1 m
    np.save(tmp_path / "wide.npy", np.zeros((30, 20), dtype=bool))
    np.save(tmp_path / "small.npy", np.zeros((10, 10), dtype=bool))
    spec = write_spec(tmp_path, {"count": 3, "window": "whole", "paths": ["right.npy", "wide.npy", "small.npy"]})
    assert main(["datagen", "check", str(spec)]) == 2
    error = capsys.readouterr().err
    assert "2 problems" in error
    assert "costmaps.paths[1]: " in error and "wide.npy: spans 3×2 m but size_m = 2.0" in error
    assert "costmaps.paths[2]: " in error and "small.npy: spans 1×1 m but size_m = 2.0" in error
    assert "Traceback" not in error


def test_crop_poses_are_uniform_per_square_metre_across_resolutions(tmp_path):
    """Two free 3 m × 3 m maps, at 0.03 m and at 0.06 m: each gets half of the windows."""
    np.save(tmp_path / "fine.npy", np.zeros((100, 100), dtype=bool))
    np.save(tmp_path / "coarse.npy", np.zeros((50, 50), dtype=bool))
    (tmp_path / "fine.yaml").write_text(
        json.dumps({"image": "fine.png", "resolution": 0.03, "origin": [0.0, 0.0, 0.0]})
    )
    from PIL import Image

    Image.fromarray(np.full((100, 100), 254, dtype=np.uint8)).save(tmp_path / "fine.png")
    spec = FilesSource(
        count=1, size_m=0.6, resolution=0.06, map_resolution=0.06,
        paths=[str(tmp_path / "fine.yaml"), str(tmp_path / "coarse.npy")],
    )  # fmt: skip
    sampler = CostmapSampler(spec)
    rng = np.random.default_rng(0)
    picks = np.array([sampler.crop_pose(rng)[0] for _ in range(4000)])
    assert abs(np.mean(picks == 0) - 0.5) < 0.03  # by cell count it would be 0.8
