"""The registry of evaluation methods is the one list of names: the spec, `validate_filters` and
`orncbf evaluate --filters` accept exactly its names and name all of them when they refuse one."""

import json

import pytest

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.evaluation import FILTERS, METHOD_NAMES, EvaluationError, validate_filters
from orncbf.evaluation.filters import LEARNED, METHODS, PLANNERS, run_cost
from orncbf.model import VARIANTS
from orncbf_cli.main import main
from schemas.evaluation import EvaluationSpecError, parse_evaluation_spec

# The names users write in specs and on the command line (docs/evaluation.md), in the order
# every refusal lists them.
NAMES = ("orn", "on", "ecbf", "sdf_cbf", "oracle", "none", "sdf_mpc", "dcbf_mpc", "orn+sdf_mpc", "on+sdf_mpc")
ACCEPTED = ", ".join(NAMES)
SPEC = {"sets": [{"name": "a", "count": 1}]}


def test_the_registry_holds_the_documented_names_each_with_a_filter_and_known_planner():
    assert METHOD_NAMES == NAMES
    assert set(LEARNED) == set(VARIANTS)  # a learned filter per model variant
    for method in METHODS.values():
        assert method.filter in FILTERS and (method.planner is None or method.planner in PLANNERS)
    assert run_cost("oracle") < run_cost("orn") < run_cost("none") == run_cost("orn+sdf_mpc@N10")


@pytest.mark.parametrize("name", NAMES)
def test_the_spec_accepts_every_registered_name(name):
    assert parse_evaluation_spec({**SPEC, "filters": [name]}).filters == (name,)


def test_the_spec_refuses_an_unknown_name_listing_every_accepted_one():
    with pytest.raises(EvaluationSpecError) as refused:
        parse_evaluation_spec({**SPEC, "filters": ["orn", "ndf_mpc"]})
    (line,) = [line for line in str(refused.value).splitlines() if "filters: filters [" in line]
    assert f"be one of {list(NAMES)}" in line


def test_validation_refuses_an_unknown_name_listing_every_accepted_one():
    with pytest.raises(EvaluationError) as refused:
        validate_filters(["none", "ndf_mpc"], DubinsCar(), {})
    assert str(refused.value) == f"filters: 'ndf_mpc' is not a filter (accepted: {ACCEPTED})"
    validate_filters(["ecbf", "oracle", "none"], DoubleIntegrator2D(), {})  # what fits passes
    with pytest.raises(
        EvaluationError, match="'sdf_cbf' is the Dubins car's SDF-CBF; double_integrator_2d uses 'ecbf'"
    ):
        validate_filters(["sdf_cbf"], DoubleIntegrator2D(), {})


def test_the_command_line_refuses_an_unknown_filter_in_one_line_with_exit_code_2(tmp_path, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({**SPEC, "sensor": {"cells": 8, "resolution": 0.25}}))
    argv = ["evaluate", str(spec), "--filters", "none,ndf_mpc", "--out", str(tmp_path / "out"), "--in-process"]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert error == f"orncbf evaluate: error: filters: 'ndf_mpc' is not a filter (accepted: {ACCEPTED})\n"
    assert not (tmp_path / "out").exists()
