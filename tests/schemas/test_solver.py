"""One solver-settings schema (`schemas.solver`) for datagen, the oracle and `orncbf solve`,
converted once into the library's `SolverSettings`."""

import argparse
import dataclasses
from typing import get_args

import pytest

from orncbf.cli.solve import add_arguments, solver_options
from orncbf.solver_settings import ACCURACIES, SolverSettings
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


def test_every_spec_option_reaches_the_library_settings() -> None:
    options = SolverSpec(accuracy="medium", tolerance=2e-3, window=0.25, max_time=7.0)
    settings = SolverSettings.from_spec(options, patch=(6, 4))
    assert settings == SolverSettings(accuracy="medium", tolerance=2e-3, window=0.25, max_time=7.0, patch=(6, 4))
    library_only = {field.name for field in dataclasses.fields(SolverSettings)} - set(SolverSpec.model_fields)
    # the patch comes from the spec's grid; the CFL number is fixed; the upwind implementation
    # ("orncbf", equal to hj_reachability's to float32 rounding, or hj's own) is the benchmarks' choice;
    # so, for now, is the positional boundary (an opt-in that changes the fixed point; adding it to the
    # spec would change every stored spec's hash)
    assert library_only == {"cfl", "patch", "upwind", "position_boundary"}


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


def test_the_solve_flags_are_the_schema_s_options_with_its_defaults() -> None:
    assert solver_options(solve_flags()) == SolverSpec()
    given = solve_flags("--accuracy", "low", "--tolerance", "0.01", "--window", "0.25", "--max-time", "3")
    assert solver_options(given) == SolverSpec(accuracy="low", tolerance=0.01, window=0.25, max_time=3.0)


def test_a_bad_solve_flag_is_named_as_the_flag() -> None:
    with pytest.raises(ValueError) as caught:
        solver_options(solve_flags("--tolerance", "0", "--max-time", "-1"))
    assert str(caught.value) == (
        "--tolerance: Input should be greater than 0 (got 0.0); --max-time: Input should be greater than 0 (got -1.0)"
    )
