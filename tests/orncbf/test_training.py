"""Training on a tiny real store: the loss falls, ORN's obstacle guarantee holds, checkpoints
describe themselves, and a crashed run resumes to the same weights as an uninterrupted one."""

import json
import math

import numpy as np
import pytest
import torch

from orncbf.checkpoints.format import MANIFEST
from orncbf.checkpoints.load import load_checkpoint, load_training_state
from orncbf.store import DatasetReader
from orncbf.training import BEST, LAST, TrainingError, fit
from orncbf.training.log import LOG_NAME, read_log
from orncbf.training.schedule import learning_rate
from schemas.train import parse_train_spec
from tests.orncbf.training_stores import cached_training_store, tiny_spec


@pytest.fixture(scope="module")
def reader():
    return DatasetReader(cached_training_store())


# ON starts closer to V (its z ≈ 0 at init, |V| is small here) and learns more slowly than ORN,
# whose d̂ term carries the obstacle geometry from the start.
@pytest.mark.parametrize(("variant", "factor"), [("orn", 0.2), ("on", 0.75)])
def test_the_loss_decreases_on_a_tiny_real_store(reader, tmp_path, variant, factor):
    spec = parse_train_spec(tiny_spec(variant=variant, epochs=4))
    records = fit(spec, reader, tmp_path, progress=False).records
    assert [r["epoch"] for r in records] == [0, 1, 2, 3]
    assert records[-1]["train_loss"] < factor * records[0]["train_loss"]
    assert records[-1]["val_loss"] < records[0]["val_loss"]
    if variant == "orn":  # on's near-zero RMSE on 16 validation samples can rise in 4 epochs while its loss falls
        assert records[-1]["val_near_zero_rmse"] < records[0]["val_near_zero_rmse"]
    patch_points = int(np.prod(reader.layout.patch_shape))
    assert all(r["val_points"] == 16 * patch_points for r in records)  # every point of the 16 validation samples
    assert all(r["val_occupied_points"] > 0 for r in records)  # both variants are checked inside obstacles


def test_orn_never_calls_an_observed_obstacle_safe(reader, tmp_path):
    spec = parse_train_spec(tiny_spec(epochs=3, obstacle_points_per_sample=256))
    for record in fit(spec, reader, tmp_path, progress=False).records:
        assert record["val_occupied_points"] > 1000  # the samples do have obstacles
        assert record["val_occupied_nonnegative"] == 0


def test_checkpoints_carry_what_a_user_needs(reader, tmp_path):
    spec = parse_train_spec(tiny_spec(epochs=2))
    result = fit(spec, reader, tmp_path, progress=False)
    best, last = load_checkpoint(result.best), load_checkpoint(result.last)
    manifest = json.loads((last.path / MANIFEST).read_text())  # as a user without orncbf reads it
    assert last.manifest.to_dict() == manifest
    assert manifest["epoch"] == 1
    assert manifest["dynamics"] == {"name": "dubins_car", "parameters": {"max_turn_rate": 1.0, "speed": 0.5}}
    assert manifest["observation"]["shape"] == [16, 16]
    assert manifest["observation"]["resolution"] == pytest.approx(0.1)
    assert manifest["observation"]["origin"] == pytest.approx([-0.8, -0.8])
    assert manifest["grid"]["patch_coordinates"] == [list(c) for c in reader.layout.patch_coordinates]
    assert manifest["sdf"]["function"] == "orncbf.sdf.signed_distance"
    assert manifest["dataset"]["spec_hash"] == reader.attributes["spec_hash"]
    assert manifest["dataset"]["uri"] == reader.uri
    assert manifest["train_spec"] == spec.model_dump(mode="json")
    assert manifest["metrics"] == result.records[-1]
    val_losses = [r["val_loss"] for r in result.records]
    assert best.manifest.epoch == int(np.argmin(val_losses))
    assert read_log(tmp_path / LOG_NAME) == result.records
    # The checkpoint alone evaluates a sample: d̂ from the manifest's frame, no train spec needed.
    sample = reader.sample(0)
    states = torch.from_numpy(reader.patch_states().reshape(-1, 3)).float()[None]
    origin = torch.tensor(manifest["observation"]["origin"])
    with torch.no_grad():
        h = last.model(torch.from_numpy(sample.sdf)[None], states, origin, manifest["observation"]["resolution"])
    assert h.shape == (1, sample.value.size) and torch.isfinite(h).all()


def test_an_existing_run_is_not_overwritten_and_a_missing_one_not_resumed(reader, tmp_path):
    spec = parse_train_spec(tiny_spec(epochs=1))
    with pytest.raises(TrainingError, match="holds no last/ checkpoint"):
        fit(spec, reader, tmp_path, resume=True, progress=False)
    fit(spec, reader, tmp_path, progress=False)
    with pytest.raises(TrainingError, match="already holds a checkpoint"):
        fit(spec, reader, tmp_path, progress=False)
    changed = parse_train_spec(tiny_spec(epochs=1, seed=5))
    with pytest.raises(TrainingError, match=r"differs in \['seed'\]"):
        fit(changed, reader, tmp_path, resume=True, progress=False)


class Crash(Exception):
    pass


def test_a_crashed_run_resumes_to_the_weights_of_an_uninterrupted_one(reader, tmp_path):
    spec = parse_train_spec(tiny_spec(epochs=4, points_per_sample=40, schedule={"milestones": [2, 3], "gamma": 0.5}))
    uninterrupted = fit(spec, reader, tmp_path / "whole", progress=False)

    def crash_after_epoch_1(record):
        if record["epoch"] == 1:
            raise Crash

    with pytest.raises(Crash):
        fit(spec, reader, tmp_path / "crashed", progress=False, on_epoch=crash_after_epoch_1)
    assert load_training_state(tmp_path / "crashed" / LAST)[1].epoch == 1
    resumed = fit(spec, reader, tmp_path / "crashed", resume=True, progress=False)
    assert [r["epoch"] for r in resumed.records] == [2, 3]
    assert [r["learning_rate"] for r in resumed.records] == [5e-4, 2.5e-4]
    whole, after = load_checkpoint(uninterrupted.last).model, load_checkpoint(resumed.last).model
    for name, tensor in whole.state_dict().items():
        assert torch.equal(after.state_dict()[name], tensor), name
    log = read_log(tmp_path / "crashed" / LOG_NAME)
    assert [r["epoch"] for r in log] == [0, 1, 2, 3]
    for mine, theirs in zip(log, uninterrupted.records, strict=True):
        assert mine["val_loss"] == theirs["val_loss"]
    assert (
        load_checkpoint(tmp_path / "crashed" / BEST).manifest.epoch
        == load_checkpoint(uninterrupted.best).manifest.epoch
    )


def test_the_schedule_is_the_paper_s_multistep_decay():
    model = torch.nn.Linear(1, 1)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    scheduler = torch.optim.lr_scheduler.MultiStepLR(optimizer, milestones=[85, 95], gamma=0.1)
    for epoch in range(100):
        expected = optimizer.param_groups[0]["lr"]
        assert math.isclose(learning_rate(1e-4, (85, 95), 0.1, epoch), expected, rel_tol=1e-12), epoch
        optimizer.step()
        scheduler.step()
    assert learning_rate(1e-4, (85, 95), 0.1, 84) == 1e-4
    assert math.isclose(learning_rate(1e-4, (85, 95), 0.1, 85), 1e-5)
    assert math.isclose(learning_rate(1e-4, (85, 95), 0.1, 99), 1e-6)
