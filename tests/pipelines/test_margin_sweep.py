"""`orncbf margin-sweep`: one evaluation per δ, the learned h shifted by each, a compact sweep.json
and its figure; bad --margins are one-line errors with exit code 2."""

import json

import pytest

from orncbf_cli.main import main
from tests.orncbf.evaluation_checkpoints import small_checkpoint

SPEC = {
    "name": "tiny",
    "dynamics": {"name": "dubins_car"},
    "goal_tolerance": 0.5,
    "time_limit": 3.0,
    "sets": [{"name": "hall", "count": 2, "seed": 3, "world": {"kind": "warehouse", "length": 8.0, "width": 8.0,
                                                               "racks": [1, 1], "boxes": [1, 1],
                                                               "rack_length": [1.0, 1.5]}}],
    "sensor": {"rate_hz": 10.0},
    "control": {"alpha": 2.6},
    "filters": ["orn"],
}  # fmt: skip


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    return small_checkpoint(tmp_path_factory.mktemp("ck") / "orn", "dubins_car", "orn", cells=16, resolution=0.25)


def test_each_margin_is_one_evaluation_and_one_row(tmp_path, checkpoint, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    out = tmp_path / "sweep"
    argv = ["margin-sweep", str(spec), "--checkpoint", str(checkpoint), "--margins", "0.5,0", "--in-process"]
    assert main([*argv, "--no-progress", "--out", str(out)]) == 0
    sweep = json.loads((out / "sweep.json").read_text())
    assert sweep["margins"] == [0.0, 0.5]
    assert [(row["margin"], row["set"], row["filter"], row["runs"]) for row in sweep["rows"]] == [
        (0.0, "hall", "orn", 2),
        (0.5, "hall", "orn", 2),
    ]
    for margin in ("0", "0.5"):
        results = json.loads((out / f"margin_{margin}" / "results.json").read_text())
        assert results["spec"]["margin"] == float(margin)
        assert results["sources"]["orn"]["margin"] == float(margin)
    # h along each run is shifted by exactly δ: same scenario, same first observation, same state
    first = [json.loads((out / f"margin_{m}" / "results.json").read_text())["runs"][0]["record"] for m in ("0", "0.5")]
    assert first[1]["h_min"] <= first[0]["h_min"] - 0.5 + 1e-9
    assert (out / "margin_sweep.png").stat().st_size > 0
    assert sweep["chosen"]["orn"]["margin"] in (0.0, 0.5) and sweep["chosen"]["orn"]["runs"] == 2
    printed = capsys.readouterr().out
    assert "δ = 0.5 hall orn: collision" in printed
    assert f"chosen δ for orn: {sweep['chosen']['orn']['margin']:g}" in printed


@pytest.mark.parametrize(
    ("margins", "message"),
    [("-0.1", "finite numbers >= 0"), ("nan", "finite numbers >= 0"), ("0,0", "twice"), ("a", "comma-separated")],
)
def test_bad_margins_are_one_line_errors(tmp_path, checkpoint, capsys, margins, message):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    argv = ["margin-sweep", str(spec), "--checkpoint", str(checkpoint), "--margins", margins, "--out", str(tmp_path)]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
