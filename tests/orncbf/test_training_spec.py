"""The train spec: paper defaults, every problem listed, pass-through model options."""

from pathlib import Path

import pytest

from orncbf.store import DatasetReader
from orncbf.training import model_config
from orncbf.training.geometry import DatasetGeometry
from schemas.train import TrainSpecError, parse_train_spec
from tests.orncbf.training_stores import cached_training_store


def test_the_defaults_are_the_paper_s():
    spec = parse_train_spec({})
    assert (spec.optimizer.name, spec.optimizer.lr) == ("adam", 1e-4)
    assert (spec.schedule.milestones, spec.schedule.gamma) == ((85, 95), 0.1)
    assert (spec.epochs, spec.batch_size) == (100, 16)
    assert (spec.loss.name, spec.loss.alpha, spec.loss.beta) == ("rwmse", 1.0, 1.0)
    assert spec.variant == "orn" and spec.points_per_sample is None
    assert spec.model.main.inputs == "normalised"
    assert spec.precision == "float32"


def test_every_problem_is_listed_with_field_and_value():
    with pytest.raises(TrainSpecError) as caught:
        parse_train_spec(
            {"epochs": 0, "loss": {"name": "l1", "gama": 2}, "schedule": {"milestones": [5, 3]}, "val_fraction": 1.0}
        )
    message = str(caught.value)
    assert message.startswith("train spec: 5 problems")
    for expected in (
        "epochs: Input should be greater than or equal to 1 (got 0)",
        "loss.name: Input should be 'rwmse' or 'mse' (got 'l1')",
        "loss.gama: unknown field; accepted: ['alpha', 'beta', 'false_safe_weight', 'name'] (got 2)",
        "schedule.milestones: milestones [5, 3] must be strictly increasing epochs >= 1",
        "val_fraction: Input should be less than 1 (got 1.0)",
    ):
        assert expected in message


def test_a_batch_smaller_than_the_workers_is_refused():
    with pytest.raises(TrainSpecError, match="batch_size = 2 must be >= num_workers = 4"):
        parse_train_spec({"batch_size": 2, "num_workers": 4})


def test_model_options_pass_through_and_raw_inputs_skip_the_featurisation():
    geometry = DatasetGeometry.from_reader(DatasetReader(cached_training_store()))
    spec = parse_train_spec({"variant": "on", "model": {"main": {"hidden": [8, 8]}, "hyper": {"latent_dim": 12}}})
    config = model_config(spec, geometry)
    assert config.variant == "on" and config.main.hidden == (8, 8) and config.hyper.latent_dim == 12
    assert config.main.feature_dim == 4  # px, py, cos θ, sin θ
    assert config.main.scale[0] == pytest.approx(2 / 0.7)  # the patch's ±0.35 m onto ±1
    raw = model_config(parse_train_spec({"model": {"main": {"inputs": "raw"}}}), geometry)
    assert raw.main.feature_dim == 3 and raw.main.scale == (1.0, 1.0, 1.0) and raw.main.offset == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("name", ["tiny", "paper"])
def test_the_shipped_train_specs_validate(name):
    import yaml

    path = Path(__file__).parents[2] / "specs" / "train" / f"{name}.yaml"
    spec = parse_train_spec(yaml.safe_load(path.read_text()))
    if name == "paper":
        assert spec == parse_train_spec({"name": "paper"})


def test_a_bare_yaml_on_gets_a_hint():
    import yaml

    with pytest.raises(TrainSpecError, match=r'variant: must be .orn. or .on., got the boolean True .*variant: "on"'):
        parse_train_spec(yaml.safe_load("variant: on"))
    assert parse_train_spec(yaml.safe_load('variant: "on"')).variant == "on"


def test_the_memory_budget_is_a_non_negative_number_of_gib():
    assert parse_train_spec({}).memory_gib == 4.0
    assert parse_train_spec({"memory_gib": 0}).memory_gib == 0
    with pytest.raises(TrainSpecError, match=r"memory_gib: Input should be greater than or equal to 0 \(got -1\)"):
        parse_train_spec({"memory_gib": -1})
