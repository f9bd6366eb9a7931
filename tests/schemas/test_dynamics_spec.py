"""One dynamics spec (`schemas.dynamics`) for the job spec and the evaluation spec, each with its own default robot."""

import pytest

from orncbf.dynamics import make_dynamics
from schemas.datagen import JobSpec
from schemas.dynamics import DynamicsSpec
from schemas.evaluation import EvaluationSpec, EvaluationSpecError, parse_evaluation_spec
from schemas.spec_file import SpecError, validate_spec

SETS = [{"name": "s", "count": 1}]


def test_both_specs_hold_the_one_dynamics_spec_with_their_own_default_robot():
    assert JobSpec.model_fields["dynamics"].annotation is DynamicsSpec
    assert EvaluationSpec.model_fields["dynamics"].annotation is DynamicsSpec
    assert JobSpec(name="x").dynamics == DynamicsSpec(name="dubins_car")
    assert parse_evaluation_spec({"sets": SETS}).dynamics == DynamicsSpec(name="double_integrator_2d")
    # parameters without a name keep each spec's default robot
    job = validate_spec(JobSpec, {"name": "x", "dynamics": {"parameters": {"speed": 0.4}}})
    assert job.dynamics == DynamicsSpec(name="dubins_car", parameters={"speed": 0.4})
    evaluation = parse_evaluation_spec({"sets": SETS, "dynamics": {"parameters": {"max_acceleration": 2}}})
    assert evaluation.dynamics.name == "double_integrator_2d"
    assert make_dynamics(evaluation.dynamics.name, evaluation.dynamics.parameters).parameters()["max_acceleration"] == 2


USER_JOB = {"name": "x", "grid": {"shape": [4, 4, 4]},
            "costmaps": {"source": "forest", "count": 1, "size_m": 0.4, "resolution": 0.1}}  # fmt: skip


@pytest.mark.parametrize(
    ("model", "data", "error"),
    [(JobSpec, USER_JOB, SpecError), (EvaluationSpec, {"sets": SETS}, EvaluationSpecError)],
)
def test_a_name_is_a_built_in_robot_or_an_import_path_in_both(model, data, error):
    with pytest.raises(error) as caught:
        validate_spec(model, {**data, "dynamics": {"name": "bicycle"}}, error)
    assert caught.value.problems == [
        "dynamics.name: must be one of ['dubins_car', 'double_integrator_2d'] or an import path "
        "'package.module:Class' (got 'bicycle')"
    ]
    user_class = validate_spec(model, {**data, "dynamics": {"name": "robots.arm:Arm", "parameters": {"links": 3}}})
    assert user_class.dynamics == DynamicsSpec(name="robots.arm:Arm", parameters={"links": 3})
