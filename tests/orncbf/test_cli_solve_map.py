"""`orncbf solve --map`: a robot-centred, model-sized window cut from a large map, as a ROS user runs it."""

import contextlib

import numpy as np
import pytest
import yaml
from PIL import Image

from orncbf_cli.main import main


@pytest.fixture
def warehouse_like(tmp_path):
    """A 6 m × 6 m map_server map at 0.03 m with a 1-px wall at x = 1.0 m (map frame, origin (-2, -2))."""
    pixels = np.full((200, 200), 254, dtype=np.uint8)
    pixels[:, 100] = 0  # column 100: x in [1.0, 1.03)
    Image.fromarray(pixels).save(tmp_path / "floor.pgm")
    fields = {"image": "floor.pgm", "resolution": 0.03, "origin": [-2.0, -2.0, 0.0], "free_thresh": 0.196}
    (tmp_path / "floor.yaml").write_text(yaml.safe_dump(fields))
    return tmp_path / "floor.yaml"


def solve(*arguments) -> int:
    return main(["solve", "--grid", "12,12,6", "--patch", "4,4", "--accuracy", "low", "--max-time", "1",
                 *map(str, arguments)])  # fmt: skip


def test_a_window_cut_from_a_map_keeps_its_1px_wall(warehouse_like, tmp_path, capsys):
    out = tmp_path / "v.npz"
    code = solve(
        "--dynamics", "dubins_car", "--param", "speed=0.4", "--param", "max_turn_rate=0.8",
        "--map", warehouse_like, "--centre", "0.5,0.3", "--size", "2.4", "--resolution", "0.2", "--out", out,
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    with np.load(out) as result:
        occupancy = result["occupancy"]
        assert occupancy.shape == (12, 12) and float(result["resolution"]) == pytest.approx(0.2)
        # the window spans x in [-0.7, 1.7): the wall at [1.0, 1.03) lies in cell 8 = [0.9, 1.1)
        assert occupancy[8].all() and not np.delete(occupancy, 8, axis=0).any()
        np.testing.assert_allclose(result["centre"], [0.5, 0.3])
        assert result["dynamics_parameters"].tolist() == ["max_turn_rate=0.8", "speed=0.4"]


def test_pgm_images_are_read_like_png(tmp_path, capsys):
    pixels = np.full((12, 12), 255, dtype=np.uint8)
    pixels[:3, :] = 0
    Image.fromarray(pixels).save(tmp_path / "grid.pgm")
    out = tmp_path / "v.npz"
    code = solve("--dynamics", "dubins_car", "--occupancy", tmp_path / "grid.pgm", "--resolution", "0.2", "--out", out)
    assert code == 0, capsys.readouterr().err
    with np.load(out) as result:
        assert result["occupancy"][:, -3:].all() and not result["occupancy"][:, :-3].any()


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--occupancy", "{map}", "--resolution", "0.2"], "--resolution: {map} carries its own resolution (0.03 m"),
        (["--map", "{map}", "--size", "2.4", "--resolution", "0.2"], "--map needs --centre x,y"),
        (["--map", "{map}", "--centre", "0.5", "--size", "2.4"], "--centre must be two numbers x,y"),
        (["--map", "{map}", "--centre", "0,0", "--size", "2.5", "--resolution", "0.2"], "--size / --resolution"),
        (["--map", "{map}", "--centre", "0,0", "--size", "-1"], "--size must be > 0 m"),
        (["--map", "{map}", "--occupancy", "{map}"], "not allowed with argument"),
        (
            ["--map", "{map}", "--centre", "0,0", "--size", "2.4", "--resolution", "0.2", "--param", "speed"],
            "--param must be NAME=VALUE",
        ),
        (
            ["--map", "{map}", "--centre", "0,0", "--size", "2.4", "--resolution", "0.2", "--param", "sped=1"],
            "dynamics 'dubins_car' parameters {'sped': 1}",
        ),
    ],
)
def test_bad_map_arguments_give_one_line_and_exit_2(warehouse_like, tmp_path, capsys, arguments, message):
    arguments = [a.replace("{map}", str(warehouse_like)) for a in arguments]
    with pytest.raises(SystemExit) if "not allowed" in message else contextlib.nullcontext():  # argparse: exit 2
        assert solve("--dynamics", "dubins_car", *arguments, "--out", tmp_path / "v.npz") == 2
    error = capsys.readouterr().err
    assert message.replace("{map}", str(warehouse_like)) in error and "Traceback" not in error
    assert not (tmp_path / "v.npz").exists()
