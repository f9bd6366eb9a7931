"""One solver-settings schema (`schemas.solver`) for datagen, the oracle and `orncbf solve`,
converted once into the library's `SolverSettings`."""

import argparse
import dataclasses
from typing import get_args

import pytest

from orncbf.cli.solve import add_arguments, solver_options
from orncbf.solver_settings import ACCURACIES, POSITION_BOUNDARIES, PositionBoundary, SolverSettings
from schemas.datagen import JobSpec
from schemas.evaluation import EvaluationSpecError, OracleSpec, parse_evaluation_spec
from schemas.solver import Accuracy, SolverSpec


def test_solver_defaults_are_the_library_s() -> None:
    # taken from the library's dataclass; this keeps a literal default from creeping back in
    library = SolverSettings()
    assert SolverSpec().model_dump() == {
        "accuracy": library.accuracy,
        "tolerance": library.tolerance,
        "window": library.window,
        "max_time": library.max_time,
    }
    assert get_args(Accuracy) == ACCURACIES
    # the default boundary is left out of the dump (every spec hashed before the field lacks it)
    assert SolverSpec().position_boundary == library.position_boundary
    assert get_args(PositionBoundary) == POSITION_BOUNDARIES


def test_every_spec_option_reaches_the_library_settings() -> None:
    options = SolverSpec(accuracy="medium", tolerance=2e-3, window=0.25, max_time=7.0)
    settings = SolverSettings.from_spec(options, patch=(6, 4))
    assert settings == SolverSettings(accuracy="medium", tolerance=2e-3, window=0.25, max_time=7.0, patch=(6, 4))
    for boundary in POSITION_BOUNDARIES:
        settings = SolverSettings.from_spec(SolverSpec(position_boundary=boundary), patch=(6, 4))
        assert settings == SolverSettings(patch=(6, 4), position_boundary=boundary)
    library_only = {field.name for field in dataclasses.fields(SolverSettings)} - set(SolverSpec.model_fields)
    # the patch comes from the spec's grid; the CFL number is fixed; the upwind implementation
    # ("orncbf", equal to hj_reachability's to float32 rounding, or hj's own) is the benchmarks' choice
    assert library_only == {"cfl", "patch", "upwind"}


def test_the_default_boundary_is_not_dumped_and_another_is() -> None:
    """A spec is stored and hashed as dumped: the default boundary, set or not, dumps as before the field."""
    before_the_field = SolverSpec().model_dump(mode="json")
    assert "position_boundary" not in before_the_field
    assert SolverSpec(position_boundary="away_from_zero").model_dump(mode="json") == before_the_field
    assert SolverSpec.model_validate(before_the_field) == SolverSpec(position_boundary="away_from_zero")
    constant = SolverSpec(position_boundary="constant")
    assert constant.model_dump(mode="json") == {**before_the_field, "position_boundary": "constant"}
    assert SolverSpec.model_validate_json(constant.model_dump_json()) == constant  # what a Ray worker reads
    oracle = OracleSpec(position_boundary="along_failure", scenarios=2)
    assert oracle.model_dump()["position_boundary"] == "along_failure" and oracle.model_dump()["scenarios"] == 2
    assert "position_boundary" not in OracleSpec(scenarios=2).model_dump()


def test_a_bad_boundary_and_a_refused_combination_are_one_line_each_with_what_is_accepted() -> None:
    sets = [{"name": "s", "count": 1}]
    with pytest.raises(EvaluationSpecError) as caught:
        parse_evaluation_spec({"sets": sets, "oracle": {"position_boundary": "mirror"}})
    assert caught.value.problems == [
        "oracle.position_boundary: Input should be 'away_from_zero', 'constant' or 'along_failure' (got 'mirror')"
    ]
    for accuracy in ("low", "medium", "very_high"):
        with pytest.raises(EvaluationSpecError) as caught:
            parse_evaluation_spec({"sets": sets, "oracle": {"accuracy": accuracy, "position_boundary": "constant"}})
        assert caught.value.problems == [
            f"oracle.position_boundary: with accuracy {accuracy!r} only 'away_from_zero' is accepted; "
            "'constant' and 'along_failure' need accuracy 'high' (orncbf's WENO3) (got 'constant')"
        ]
        assert SolverSpec(accuracy=accuracy, position_boundary="away_from_zero").accuracy == accuracy


def test_the_job_spec_and_the_oracle_use_the_one_schema() -> None:
    assert JobSpec.model_fields["solver"].annotation is SolverSpec
    assert issubclass(OracleSpec, SolverSpec)
    spec = parse_evaluation_spec({"sets": [{"name": "s", "count": 1}], "oracle": {"accuracy": "low", "window": 1.0}})
    settings = SolverSettings.from_spec(spec.oracle, patch=spec.oracle.patch)
    assert (settings.accuracy, settings.window, settings.tolerance, settings.patch) == ("low", 1.0, 1e-3, (8, 8))
    with pytest.raises(EvaluationSpecError, match=r"oracle.accuracy: Input should be 'low', 'medium', 'high'"):
        parse_evaluation_spec({"sets": [{"name": "s", "count": 1}], "oracle": {"accuracy": "ultra"}})


def solve_flags(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    required = ["--dynamics", "dubins_car", "--occupancy", "m.npy", "--grid", "12,12,8", "--out", "v.npz"]
    return parser.parse_args([*required, *argv])


def test_the_solve_flags_are_the_schema_s_options_with_its_defaults(capsys) -> None:
    assert solver_options(solve_flags()) == SolverSpec()
    given = solve_flags("--accuracy", "low", "--tolerance", "0.01", "--window", "0.25", "--max-time", "3")
    assert solver_options(given) == SolverSpec(accuracy="low", tolerance=0.01, window=0.25, max_time=3.0)
    given = solve_flags("--position-boundary", "constant")
    assert solver_options(given) == SolverSpec(position_boundary="constant")
    with pytest.raises(SystemExit):
        solve_flags("--position-boundary", "mirror")
    refused = capsys.readouterr().err
    assert "--position-boundary" in refused and all(boundary in refused for boundary in POSITION_BOUNDARIES)


def test_a_bad_solve_flag_is_named_as_the_flag() -> None:
    with pytest.raises(ValueError) as caught:
        solver_options(solve_flags("--tolerance", "0", "--max-time", "-1"))
    assert str(caught.value) == (
        "--tolerance: Input should be greater than 0 (got 0.0); --max-time: Input should be greater than 0 (got -1.0)"
    )
    with pytest.raises(ValueError) as caught:
        solver_options(solve_flags("--accuracy", "low", "--position-boundary", "along_failure"))
    assert str(caught.value) == (
        "--position-boundary: with accuracy 'low' only 'away_from_zero' is accepted; "
        "'constant' and 'along_failure' need accuracy 'high' (orncbf's WENO3) (got 'along_failure')"
    )
