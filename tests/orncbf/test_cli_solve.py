"""`orncbf solve` as a user runs it: a subprocess, real files, exit codes and one-line errors."""

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image


def orncbf(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "orncbf_cli", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300
    )


@pytest.fixture(scope="module")
def costmap(tmp_path_factory):
    occupancy = np.zeros((12, 12), dtype=bool)
    occupancy[9:, :] = True
    path = tmp_path_factory.mktemp("maps") / "wall.npy"
    np.save(path, occupancy)
    return path, occupancy


def test_solve_writes_value_failure_coordinates_and_convergence(costmap, tmp_path):
    path, occupancy = costmap
    out, plot = tmp_path / "v.npz", tmp_path / "v.png"
    done = orncbf(
        "solve", "--dynamics", "dubins_car", "--occupancy", path, "--resolution", 0.25, "--grid", "12,12,8",
        "--patch", "4,4", "--accuracy", "medium", "--out", out, "--plot", plot,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with np.load(out, allow_pickle=False) as result:
        assert result["value"].shape == (12, 12, 8) and result["failure"].shape == (12, 12, 8)
        np.testing.assert_allclose(result["px"], (np.arange(12) - 5.5) * 0.25)
        assert result["theta"].shape == (8,) and bool(result["converged"])
        assert float(result["final_time"]) < 0 and float(result["last_delta"]) < 1e-3
        assert np.all(result["value"] <= result["failure"] + 1e-6)
        np.testing.assert_array_equal(result["occupancy"], occupancy)
    with Image.open(plot) as figure:
        assert figure.size[0] > 400


def test_solve_reads_png_and_ros_maps(tmp_path):
    pixels = np.full((10, 10), 255, dtype=np.uint8)
    pixels[:2, :] = 0  # dark top rows = obstacles at the top of the map (+y)
    Image.fromarray(pixels).save(tmp_path / "map.pgm")
    (tmp_path / "map.yaml").write_text(
        "image: map.pgm\nresolution: 0.3\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    out = tmp_path / "v.npz"
    done = orncbf(
        "solve", "--dynamics", "double_integrator_2d", "--occupancy", tmp_path / "map.yaml", "--grid", "10,10,5,5",
        "--patch", "4,4", "--accuracy", "low", "--max-time", 2, "--out", out,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    with np.load(out) as result:
        assert result["occupancy"][:, -2:].all() and not result["occupancy"][:, :-2].any()
        np.testing.assert_allclose(float(result["resolution"]), 0.3)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"--dynamics": "bicycle"}, "dynamics 'bicycle' is unknown"),
        ({"--grid": "12,13,8"}, "must start with the costmap's cells per side"),
        ({"--grid": "12,12"}, "has 2 dims but dubins_car has 3 states"),
        ({"--grid": "12,x,8"}, "--grid must be comma-separated integers"),
        ({"--occupancy": "missing.npy"}, "missing.npy"),
        ({"--occupancy": "map.txt"}, "unsupported file type"),
        ({"--resolution": "-1"}, "--resolution must be > 0"),
        ({"--out": "v.txt"}, "--out must end in .npz"),
        ({"--patch": "5,4"}, "parity"),
        ({"--accuracy": "ultra"}, "invalid choice"),
        ({"--tolerance": "0"}, "--tolerance: Input should be greater than 0 (got 0.0)"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(costmap, tmp_path, change, message):
    path, _ = costmap
    (tmp_path / "map.txt").write_text("0 1")
    options = {
        "--dynamics": "dubins_car", "--occupancy": path, "--resolution": "0.25", "--grid": "12,12,8",
        "--patch": "4,4", "--out": tmp_path / "v.npz",
    }  # fmt: skip
    options.update(change)
    arguments = [str(part) for pair in options.items() for part in pair]
    done = orncbf("solve", *arguments, cwd=tmp_path)
    assert done.returncode == 2
    assert message in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "v.npz").exists()
