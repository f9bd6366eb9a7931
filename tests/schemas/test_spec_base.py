"""The one spec reader, strict base and error formatter (`schemas.spec_file`, `schemas.base`,
`schemas.problems`), on the real spec types."""

import json

import pytest
import yaml
from pydantic import ValidationError

from schemas.base import StrictModel
from schemas.datagen import JobSpec
from schemas.evaluation import EvaluationSpec, EvaluationSpecError, parse_evaluation_spec
from schemas.problems import describe_problems
from schemas.spec_file import SpecError, read_spec_file, validate_spec
from schemas.train import TrainSpec, TrainSpecError, parse_train_spec


def refusal(path, error=SpecError) -> str:
    with pytest.raises(error) as caught:
        read_spec_file(path, error)
    assert caught.value.source == str(path)
    assert len(caught.value.problems) == 1 and "\n" not in str(caught.value)
    return str(caught.value)


@pytest.mark.parametrize("name", ["spec.yaml", "spec.yml", "spec.json", "SPEC.YAML"])
def test_yaml_and_json_files_are_read(tmp_path, name):
    path = tmp_path / name
    path.write_text(json.dumps({"name": "x", "epochs": 2}))  # JSON is YAML too
    assert read_spec_file(path) == {"name": "x", "epochs": 2}


@pytest.mark.parametrize("name", ["spec.toml", "spec", "spec.yaml.txt"])
def test_other_suffixes_are_refused_with_the_accepted_ones(tmp_path, name):
    path = tmp_path / name
    path.write_text("name: x\n")
    assert "a spec is one of ['.yaml', '.yml', '.json']" in refusal(path)


@pytest.mark.parametrize(("name", "text"), [("a.yaml", ""), ("b.yml", "  \n\n"), ("c.json", ""), ("d.json", "\n")])
def test_an_empty_file_is_refused_with_how_to_take_the_defaults(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    message = refusal(path, TrainSpecError)
    assert message == f"train spec {path}: the file is empty; a spec is a mapping of fields ({{}} takes every default)"
    path.write_text("{}")
    assert parse_train_spec(read_spec_file(path, TrainSpecError)) == parse_train_spec({})


def test_a_yaml_file_of_comments_alone_holds_no_fields(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text("# name: x\n")
    assert "the file holds no fields" in refusal(path)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        ("spec.yaml", "name: [unclosed\n", "not valid YAML: "),
        ("spec.json", '{"name": ', "not valid JSON: "),
        ("spec.yaml", "- 1\n- 2\n", "the top level must be a mapping of fields, got list"),
        ("spec.json", '"name"', "the top level must be a mapping of fields, got str"),
    ],
)
def test_unparsable_files_and_other_top_levels_are_refused(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    assert message in refusal(path)


def test_a_missing_file_cannot_be_read(tmp_path):
    assert "cannot read the file (No such file or directory)" in refusal(tmp_path / "missing.yaml")


# --- YAML booleans ------------------------------------------------------------------------


def train_problems(text: str) -> list[str]:
    with pytest.raises(TrainSpecError) as caught:
        parse_train_spec(yaml.safe_load(text))
    return caught.value.problems


def test_a_bare_on_in_a_name_field_is_refused_with_the_quoted_name():
    assert train_problems("variant: on") == [
        "variant: must be 'orn' or 'on', got the boolean True "
        '(YAML reads a bare on as true, like yes and true: quote it, e.g. variant: "on")'
    ]
    assert parse_train_spec(yaml.safe_load('variant: "on"')).variant == "on"


@pytest.mark.parametrize("word", ["yes", "on", "true", "no", "off", "false"])
def test_booleans_in_number_and_section_fields_are_refused_in_every_spelling(word):
    (epochs,) = train_problems(f"epochs: {word}")  # pydantic alone would read true as 1 epoch
    assert epochs.startswith(f"epochs: must be an integer, got the boolean {word in ('yes', 'on', 'true')}")
    (calibration,) = train_problems(f"calibration: {word}")  # `no` does not switch calibration off: null does
    assert calibration.startswith("calibration: must be a mapping of fields or null, got the boolean")
    assert "YAML reads a bare " in calibration


@pytest.mark.parametrize(("word", "value"), [("yes", True), ("on", True), ("off", False), ("no", False)])
def test_boolean_fields_keep_what_yaml_reads(word, value):
    assert parse_train_spec(yaml.safe_load(f"tensorboard: {word}")).tensorboard is value


def test_a_boolean_in_a_list_of_names_names_the_item():
    with pytest.raises(EvaluationSpecError) as caught:
        parse_evaluation_spec(yaml.safe_load("sets: [{name: s, count: 1}]\nfilters: [orn, on, none]"))
    assert caught.value.problems == [
        "filters: item 1 must be a string, got the boolean True (YAML reads a bare on as true, like yes and true: "
        'quote it, e.g. "on")'
    ]


def test_a_json_boolean_is_refused_alike_and_free_form_parameters_keep_theirs():
    with pytest.raises(SpecError, match=r"^spec: seed: must be an integer, got the boolean True"):
        validate_spec(JobSpec, json.loads('{"name": "x", "seed": true}'))
    costmaps = {"source": "forest", "count": 1, "size_m": 1.0, "resolution": 0.1}
    dynamics = {"name": "pkg.mod:Robot", "parameters": {"flag": True}}
    spec = validate_spec(
        JobSpec, {"name": "x", "dynamics": dynamics, "grid": {"shape": [10, 10, 5]}, "costmaps": costmaps}
    )
    assert spec.dynamics.parameters == {"flag": True}


def test_the_other_problems_are_listed_beside_a_boolean():
    problems = train_problems("variant: on\nepochs: 0\nloss: {name: l1, alpha: off}\nbatch_sise: 3")
    fields = [problem.partition(":")[0] for problem in problems]
    assert fields == ["variant", "loss.name", "loss.alpha", "epochs", "batch_sise"]  # in the model's order
    assert problems[2].startswith("loss.alpha: must be a number, got the boolean False")


def test_the_checks_of_nested_models_are_listed_beside_a_boolean():
    text = """
    sets: [{name: s, count: 1, world: {radius: 0.5, radius_range: [0.2, 1]}}, {name: t, count: 1, world: {kind: moon}}]
    time_limit: yes
    stall: {speeed: 1}
    """
    with pytest.raises(EvaluationSpecError) as caught:
        parse_evaluation_spec(yaml.safe_load(text))
    assert caught.value.problems == [
        "time_limit: must be a number, got the boolean True (YAML reads a bare on as true, like yes and true)",
        "stall.speeed: unknown field; accepted: ['duration', 'speed'] (got 1)",
        "sets.0.world: give radius or radius_range, not both",
        "sets.1.world.kind: got 'moon', expected one of ['forest', 'warehouse']",
    ]  # and no "sets: Tuple should have at least 1 item": that follows from the two above


# --- the formatter ---------------------------------------------------------------------------


def problems_of(model, data) -> list[str]:
    with pytest.raises(ValidationError) as caught:
        model.model_validate(data)
    return describe_problems(caught.value, model)


def test_problems_name_the_written_path_without_union_tags():
    costmaps = {"source": "forest", "count": 0, "size_m": 2.0, "resolution": 0.1, "trees": 3}
    problems = problems_of(JobSpec, {"name": "x", "costmaps": costmaps})
    assert "costmaps.count: Input should be greater than or equal to 1 (got 0)" in problems
    assert any(p.startswith("costmaps.trees: unknown field; accepted: ['clearance', 'count'") for p in problems)
    nested = problems_of(EvaluationSpec, {"sets": [{"name": "s", "count": 1, "world": {"kind": "warehouse", "x": 1}}]})
    assert nested[0].startswith("sets.0.world.x: unknown field; accepted: ['blocking', 'box_size'")


def test_union_tags_missing_or_unknown_list_the_accepted_ones():
    assert problems_of(JobSpec, {"name": "x", "costmaps": {"count": 1}}) == [
        "costmaps.source: required, one of ['forest', 'warehouse', 'files', 'scenes']"
    ]
    assert problems_of(JobSpec, {"name": "x", "costmaps": {"source": "moon", "count": 1}}) == [
        "costmaps.source: got 'moon', expected one of ['forest', 'warehouse', 'files', 'scenes']"
    ]


def test_each_problem_is_one_line_with_the_value_cut_short():
    problems = problems_of(TrainSpec, {"name": "x" * 500 + "\n", "epochs": 0, "loss": {"alpha": -1}})
    assert len(problems) == 2 and all("\n" not in p for p in problems)
    assert problems == [
        "loss.alpha: Input should be greater than or equal to 0 (got -1)",
        "epochs: Input should be greater than or equal to 1 (got 0)",
    ]
    long_name = problems_of(TrainSpec, {"variant": "o" * 500})[0]
    assert long_name.endswith("...)") and len(long_name) < 250


def test_missing_fields_and_checks_of_a_whole_model():
    assert problems_of(JobSpec, {}) == ["name: required, but missing"]
    assert problems_of(TrainSpec, {"batch_size": 2, "num_workers": 4}) == [
        "(top level): batch_size = 2 must be >= num_workers = 4 (each worker takes a share of every batch)"
    ]  # the check names the values: the whole mapping is not repeated


def test_a_spec_error_is_one_line_per_problem():
    assert str(SpecError(["a: wrong"], source="x.yaml")) == "spec x.yaml: a: wrong"
    assert str(TrainSpecError(["a: wrong", "b: wrong"])) == "train spec: 2 problems\n  - a: wrong\n  - b: wrong"
    with pytest.raises(TrainSpecError, match="the top level must be a mapping of fields, got list"):
        parse_train_spec([1])


def test_the_strict_base_is_frozen_and_refuses_unknown_fields():
    class Options(StrictModel):
        count: int = 1

    with pytest.raises(ValidationError, match="Extra inputs"):
        Options.model_validate({"cuont": 2})
    with pytest.raises(ValidationError, match="frozen"):
        Options().count = 2  # type: ignore[misc]
