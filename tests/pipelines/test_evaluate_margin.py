"""`orncbf evaluate --margin`: the δ the learned filters subtract from h, over the checkpoint's own;
the value used goes into results.json; a bad value is a one-line error, exit 2, before Ray starts."""

import json

import pytest
import ray

from orncbf.checkpoints.margin import MarginSamples, SafetyMargin
from orncbf.checkpoints.write import update_manifest
from orncbf_cli.main import main
from tests.orncbf.evaluation_checkpoints import small_checkpoint

SPEC = {
    "name": "margin",
    "dynamics": {"name": "dubins_car"},
    "time_limit": 0.5,
    "sets": [{"name": "forest", "count": 1, "seed": 0, "world": {"kind": "forest", "obstacles": 3, "length": 6.0}}],
    "sensor": {"rate_hz": 10.0},
    "control": {"alpha": 2.6, "rate_hz": 50.0},
    "filters": ["orn"],
    "trajectory_plots": 1,
}
CALIBRATED = 0.15


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = small_checkpoint(tmp_path_factory.mktemp("margin") / "orn", "dubins_car", "orn", cells=16, resolution=0.25)
    samples = MarginSamples(store="/stores/x", split="val", observations=40)
    margin = SafetyMargin(
        delta=CALIBRATED, epsilon=0.01, confidence=0.95, nodes=900, false_safe=1, upper_bound=0.0053, costmaps=5,
        samples=samples,
    )  # fmt: skip
    return update_manifest(path, margin=margin)


def evaluate(tmp_path, checkpoint, name, *extra, spec=None):
    spec_path = tmp_path / f"{name}.json"
    spec_path.write_text(json.dumps(spec or SPEC))
    out = tmp_path / name
    argv = ["evaluate", str(spec_path), "--checkpoint", str(checkpoint), "--out", str(out), "--no-progress", *extra]
    return main(argv), out


def test_the_margin_used_is_recorded_and_shifts_h_by_exactly_its_value(tmp_path, checkpoint):
    results = {}
    for name, extra in (("own", ()), ("zero", ("--margin", "0")), ("override", ("--margin", "0.4"))):
        code, out = evaluate(tmp_path, checkpoint, name, "--in-process", *extra)
        assert code == 0
        results[name] = json.loads((out / "results.json").read_text())
    assert [results[n]["sources"]["orn"]["margin"] for n in ("own", "zero", "override")] == [CALIBRATED, 0.0, 0.4]
    assert [results[n]["spec"]["margin"] for n in ("own", "zero", "override")] == [None, 0.0, 0.4]
    # h at the start: the same state and the same first observation, so h − δ differs by δ alone.
    first = {name: result["series"][0]["series"]["h"][0] for name, result in results.items()}
    assert first["zero"] - first["own"] == pytest.approx(CALIBRATED, abs=1e-9)
    assert first["zero"] - first["override"] == pytest.approx(0.4, abs=1e-9)

    code, out = evaluate(tmp_path, checkpoint, "spec", "--in-process", spec={**SPEC, "margin": 0.25})
    assert code == 0 and json.loads((out / "results.json").read_text())["sources"]["orn"]["margin"] == 0.25


@pytest.mark.parametrize("value", ["-0.1", "nan", "inf", "-inf"])
def test_a_bad_margin_exits_2_in_one_line_before_ray_starts(tmp_path, checkpoint, capsys, value):
    code, out = evaluate(tmp_path, checkpoint, "bad", f"--margin={value}")
    assert code == 2
    error = capsys.readouterr().err.strip()
    assert error == (
        f"orncbf evaluate: error: --margin must be a finite number >= 0 (metres subtracted from h), got {float(value)}"
    )
    assert not out.exists() and not ray.is_initialized()


def test_a_bad_margin_in_the_spec_is_refused_naming_the_field(tmp_path, checkpoint, capsys):
    code, out = evaluate(tmp_path, checkpoint, "bad", spec={**SPEC, "margin": -1})
    assert code == 2 and "margin: Input should be greater than or equal to 0" in capsys.readouterr().err
    assert not out.exists()
