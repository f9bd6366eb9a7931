"""The served weights, fed to the numpy runtime, reproduce the checkpoint's torch h and autograd ∇h (1e-5),
in the robot frame for plain grids and shifted into the grid's own frame for ROS grids."""

import numpy as np
import pytest
import torch

from orncbf.checkpoints.load import load_checkpoint
from orncbf.client import ModelClient
from orncbf.dynamics import make_dynamics
from orncbf.occupancy_codecs import ros_message
from orncbf.runtime import MainNetwork
from orncbf.sdf import signed_distance
from tests.orncbf.runtime_payloads import random_states
from tests.services.conftest import TOKEN
from tests.services.servers import RESOLUTION, SHAPE

ORIGIN = np.array([-SHAPE[0] * RESOLUTION / 2, -SHAPE[1] * RESOLUTION / 2])


def random_grid(rng):
    return rng.random(SHAPE) < 0.15


def torch_h_and_gradient(model, occupancy, states):
    """The checkpoint's own h(x) = d̂ − softplus(z) (or z) in float64 from the same observation, and autograd ∇h."""
    sdf = signed_distance(occupancy, RESOLUTION)
    with torch.inference_mode():
        params = model.emit(torch.from_numpy(sdf)[None])  # float32, as the server emits them
    params = {name: value.double() for name, value in params.items()}
    x = torch.tensor(states, dtype=torch.float64)[None].requires_grad_(True)
    h = model.evaluate(params, torch.from_numpy(sdf).double()[None], x, torch.tensor(ORIGIN), RESOLUTION)
    (gradient,) = torch.autograd.grad(h.sum(), x)
    return h[0].detach().numpy(), gradient[0].numpy()


@pytest.fixture(scope="module")
def torch_model(checkpoint):
    return load_checkpoint(checkpoint).model


def test_weights_reproduce_torch_h_and_gradient_at_random_states(server, torch_model):
    rng = np.random.default_rng(11)
    dubins = make_dynamics("dubins_car")
    with ModelClient(server.url) as client:
        for _ in range(3):
            occupancy = random_grid(rng)
            network = client.weights(occupancy, RESOLUTION)
            states = random_states(rng, dubins, 200, span=4.0)  # beyond the grid too: clamped d̂
            h, gradient = network.value_and_gradient(states)
            reference_h, reference_gradient = torch_h_and_gradient(torch_model, occupancy, states)
            np.testing.assert_allclose(h, reference_h, rtol=0, atol=1e-5)
            np.testing.assert_allclose(gradient, reference_gradient, rtol=0, atol=1e-5)
            single_h, single_gradient = network.value_and_gradient(states[0])
            assert abs(single_h - reference_h[0]) < 1e-5
            np.testing.assert_allclose(single_gradient, reference_gradient[0], atol=1e-5)


def test_ros_weights_are_the_same_cbf_in_the_grids_frame(server, torch_model):
    rng = np.random.default_rng(12)
    occupancy = random_grid(rng)
    corner = np.array([7.25, -31.5])
    centre = corner + np.array(SHAPE) * RESOLUTION / 2
    states = random_states(rng, make_dynamics("dubins_car"), 100, span=3.0)
    with ModelClient(server.url) as client:
        network = client.weights(ros_message(occupancy, RESOLUTION, origin=tuple(corner), frame_id="odom"))
    shifted = states + np.array([*centre, 0.0])  # the same physical states, in odom
    h, gradient = network.value_and_gradient(shifted)
    reference_h, reference_gradient = torch_h_and_gradient(torch_model, occupancy, states)
    np.testing.assert_allclose(h, reference_h, rtol=0, atol=1e-5)
    np.testing.assert_allclose(gradient, reference_gradient, rtol=0, atol=1e-5)


def test_evaluate_endpoint_matches_the_runtime_on_the_weights(server):
    rng = np.random.default_rng(13)
    occupancy = random_grid(rng)
    states = random_states(rng, make_dynamics("dubins_car"), 50, span=2.0)
    with ModelClient(server.url) as client:
        served_h, served_gradient = client.evaluate(occupancy, states, RESOLUTION)
        h, gradient = client.weights(occupancy, RESOLUTION).value_and_gradient(states)
    np.testing.assert_allclose(served_h, h, rtol=0, atol=1e-12)
    np.testing.assert_allclose(served_gradient, gradient, rtol=0, atol=1e-12)


def test_on_variant_with_four_states_behind_auth(auth_server, on_checkpoint):
    rng = np.random.default_rng(14)
    occupancy = random_grid(rng)
    model = load_checkpoint(on_checkpoint).model
    states = random_states(rng, make_dynamics("double_integrator_2d"), 100, span=3.0)
    with ModelClient(auth_server.url, token=TOKEN) as client:
        payload = client.weights_payload(occupancy, RESOLUTION)
        assert payload["variant"] == "on" and payload["output"] == "linear"
        assert payload["state_names"] == ["px", "py", "vx", "vy"]
        h, gradient = MainNetwork.from_payload(payload).value_and_gradient(states)
    reference_h, reference_gradient = torch_h_and_gradient(model, occupancy, states)
    np.testing.assert_allclose(h, reference_h, rtol=0, atol=1e-5)
    np.testing.assert_allclose(gradient, reference_gradient, rtol=0, atol=1e-5)
