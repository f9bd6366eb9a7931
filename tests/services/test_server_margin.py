"""The safety margin δ from the manifest through `orncbf serve` (a real uvicorn on 127.0.0.1) to
/v1/model and /v1/weights, into the numpy runtime: h equals the model's h − δ, as in-process."""

import json
import subprocess

import numpy as np
import pytest
import torch

from orncbf.checkpoints.load import load_checkpoint
from orncbf.checkpoints.manifest import manifest_sha256
from orncbf.checkpoints.margin import MarginSamples, SafetyMargin
from orncbf.checkpoints.write import update_manifest
from orncbf.client import ModelClient
from orncbf.dynamics import make_dynamics
from orncbf.evaluation.learned import ModelPayloads
from orncbf.runtime import MainNetwork
from orncbf.sdf import signed_distance
from orncbf.sim import Observation
from tests.orncbf.runtime_payloads import random_states
from tests.services.servers import REPOSITORY, RESOLUTION, SHAPE, ServerProcess, orncbf_command, small_checkpoint

ORIGIN = np.array([-SHAPE[0] * RESOLUTION / 2, -SHAPE[1] * RESOLUTION / 2])
MARGIN = SafetyMargin(
    delta=0.3125,
    epsilon=0.01,
    confidence=0.95,
    nodes=4000,
    false_safe=17,
    upper_bound=0.0063,
    costmaps=12,
    samples=MarginSamples(store="/stores/x", spec_hash="abc", split="val", observations=96),
    min_delta=0.3125,  # δ raised to a floor above the certified one: both travel with it
    certified_delta=0.05,
)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("margin")
    calibrated = small_checkpoint(root / "calibrated", seed=3)
    update_manifest(calibrated, margin=MARGIN)
    return {"calibrated": calibrated, "plain": small_checkpoint(root / "plain", seed=3)}


@pytest.fixture(scope="module")
def servers(checkpoints):
    started = {name: ServerProcess(path) for name, path in checkpoints.items()}
    try:
        yield {name: process.wait_ready() for name, process in started.items()}
    finally:
        for process in started.values():
            process.stop()


def model_h(model, occupancy, states):
    """The checkpoint's torch h at `states` of one observation (float64 main network on float32 Θ)."""
    sdf = signed_distance(occupancy, RESOLUTION)
    with torch.inference_mode():
        params = {k: v.double() for k, v in model.emit(torch.from_numpy(sdf)[None]).items()}
        x = torch.tensor(states, dtype=torch.float64)[None]
        return model.evaluate(params, torch.from_numpy(sdf).double()[None], x, torch.tensor(ORIGIN), RESOLUTION)[0]


def test_the_margin_goes_from_the_manifest_through_the_server_into_the_runtime(servers, checkpoints):
    rng = np.random.default_rng(21)
    occupancy = rng.random(SHAPE) < 0.15
    states = random_states(rng, make_dynamics("dubins_car"), 100, span=2.5)
    model = load_checkpoint(checkpoints["calibrated"]).model
    reference = model_h(model, occupancy, states).numpy()
    with ModelClient(servers["calibrated"].url) as client:
        info = client.model_info()
        payload = client.weights_payload(occupancy, RESOLUTION)
        evaluated_h, evaluated_gradient = client.evaluate(occupancy, states, RESOLUTION)
    assert SafetyMargin.from_dict(info["margin"]) == MARGIN
    assert payload["margin"] == MARGIN.delta
    network = MainNetwork.from_payload(payload)
    h, gradient = network.value_and_gradient(states)
    np.testing.assert_allclose(h, reference - MARGIN.delta, rtol=0, atol=1e-5)
    np.testing.assert_allclose(evaluated_h, h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(evaluated_gradient, gradient, rtol=0, atol=1e-12)

    # The in-process evaluation path (`ModelPayloads`) gives the runtime the same h.
    observation = Observation(occupancy, np.zeros(2), RESOLUTION, 0.0)
    local = ModelPayloads(model, margin=MARGIN.delta)(observation, ("px", "py", "theta"))
    assert local["margin"] == MARGIN.delta
    np.testing.assert_allclose(MainNetwork.from_payload(local).value(states), h, rtol=0, atol=1e-9)

    # ∇h does not see δ: the uncalibrated twin (same seed, same weights) has the same gradient, h + δ.
    with ModelClient(servers["plain"].url) as client:
        plain_info = client.model_info()
        plain_payload = client.weights_payload(occupancy, RESOLUTION)
    assert plain_info["margin"] is None and plain_payload["margin"] == 0.0
    plain_h, plain_gradient = MainNetwork.from_payload(plain_payload).value_and_gradient(states)
    np.testing.assert_allclose(plain_h - MARGIN.delta, h, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plain_gradient, gradient)


def test_serving_a_checkpoint_with_a_bad_margin_exits_2_in_one_line(tmp_path):
    checkpoint = small_checkpoint(tmp_path / "bad")
    manifest = json.loads((checkpoint / "manifest.json").read_text())  # a margin no writer would write
    manifest["margin"] = {**MARGIN.to_dict(), "delta": -0.1}
    manifest["manifest_sha256"] = manifest_sha256(manifest)
    (checkpoint / "manifest.json").write_text(json.dumps(manifest))
    command = orncbf_command("serve", "--checkpoint", checkpoint, "--port", "0")
    done = subprocess.run(command, cwd=REPOSITORY, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    error = done.stderr.strip()
    assert len(error.splitlines()) == 1
    assert "bad margin (margin.delta = -0.1 must be >= 0)" in error
