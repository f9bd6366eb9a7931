"""The hypernetwork/main-network model: equivalences, init scale, shapes, configs, payload."""

import json
import math

import numpy as np
import pytest
import torch

from orncbf.dynamics import DoubleIntegrator2D, DubinsCar
from orncbf.grid import StateGrid, central_patch_slices
from orncbf.interpolation import bilinear as bilinear_numpy
from orncbf.model import (
    CBFModel,
    HyperNetworkConfig,
    MainNetworkSpec,
    ModelConfig,
    ModelConfigError,
    featurise,
    main_network,
    sine,
)
from orncbf.runtime.payload_format import FORMAT as PAYLOAD_FORMAT
from orncbf.sdf import signed_distance
from tests.orncbf.reference_main_network import PlainMainNetwork

SMALL = HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=32)


def random_sdf(rng, batch, shape, resolution, density=0.15):
    grids = [signed_distance(rng.uniform(size=shape) < density, resolution) for _ in range(batch)]
    return torch.tensor(np.stack(grids))


def robot_origin(shape, resolution):
    return torch.tensor([-shape[0] * resolution / 2, -shape[1] * resolution / 2])


def patch_states(grid, patch=(4, 4)):
    return torch.tensor(grid.states(central_patch_slices(grid.shape, patch)).reshape(-1, grid.ndim))


DUBINS = StateGrid.for_costmap(DubinsCar(), (12, 12, 8), 0.1)
DOUBLE_INTEGRATOR = StateGrid.for_costmap(DoubleIntegrator2D(), (12, 12, 5, 5), 0.1)


def test_features_map_the_patch_onto_unit_box_and_wrap_heading():
    spec = MainNetworkSpec.for_state_grid(DUBINS, patch=(4, 4))
    features = featurise(patch_states(DUBINS), spec)  # (N, 4): px, py, cos θ, sin θ
    assert features.shape[-1] == spec.feature_dim == 4
    torch.testing.assert_close(features[:, :2].amin(0), torch.tensor([-1.0, -1.0], dtype=torch.float64))
    torch.testing.assert_close(features[:, :2].amax(0), torch.tensor([1.0, 1.0], dtype=torch.float64))
    wrap = featurise(torch.tensor([[0.1, 0.2, -math.pi], [0.1, 0.2, math.pi]]), spec)
    torch.testing.assert_close(wrap[0], wrap[1])
    spec_di = MainNetworkSpec.for_state_grid(DOUBLE_INTEGRATOR, patch=(4, 4))
    assert spec_di.scale[2:] == (0.5, 0.5) and spec_di.feature_dim == 4  # velocities over ±2 m/s


@pytest.mark.parametrize("grid", [DUBINS, DOUBLE_INTEGRATOR], ids=["dubins", "double_integrator"])
def test_batched_main_network_equals_plain_module_per_observation(grid):
    rng = np.random.default_rng(0)
    spec = MainNetworkSpec.for_state_grid(grid, patch=(4, 4))
    model = CBFModel(ModelConfig("orn", spec, SMALL)).double()
    sdf = random_sdf(rng, 3, (12, 12), 0.1).double()
    states = torch.tensor(rng.uniform(-0.5, 0.5, size=(3, 50, grid.ndim)))
    features = featurise(states, spec)
    params = model.emit(sdf)
    batched = main_network(features, params)  # (3, 50)
    for b in range(3):
        plain = PlainMainNetwork(spec).double()
        plain.load_state_dict({name: tensor[b] for name, tensor in params.items()})
        torch.testing.assert_close(batched[b], plain(features[b]), rtol=0, atol=1e-6)
        # and the same in float32, the training dtype
        plain32 = PlainMainNetwork(spec)
        plain32.load_state_dict({name: tensor[b].float() for name, tensor in params.items()})
        single = main_network(features[b : b + 1].float(), {k: v[b : b + 1].float() for k, v in params.items()})
        torch.testing.assert_close(single[0], plain32(features[b].float()), rtol=0, atol=1e-5)


def test_params_argument_reproduces_the_plain_forward():
    torch.manual_seed(1)
    spec = MainNetworkSpec.for_state_grid(DUBINS, patch=(4, 4))
    network = PlainMainNetwork(spec)
    features = featurise(patch_states(DUBINS).float(), spec)
    own = {name: p.detach().clone() for name, p in network.named_parameters()}
    torch.testing.assert_close(network(features, params=own), network(features), rtol=0, atol=0)
    other = PlainMainNetwork(spec)
    assert not torch.allclose(network(features, params=dict(other.named_parameters())), network(features))


def test_emitted_parameters_start_with_siren_variance_and_depend_on_the_observation():
    """Hyperfan-in (Chang et al. 2020): E[θ²] matches SIREN's variance per layer at init."""
    rng = np.random.default_rng(2)
    spec = MainNetworkSpec.for_state_grid(StateGrid.for_costmap(DubinsCar(), (24, 24, 8), 0.25))
    sdf = random_sdf(rng, 8, (24, 24), 0.25)
    seeds = range(8)  # pooled over initialisations: the last layer has only 8 weights
    ratios: dict[str, list[float]] = {}
    spread: list[float] = []
    for seed in seeds:
        torch.manual_seed(seed)
        with torch.no_grad():
            params = CBFModel(ModelConfig("orn", spec)).emit(sdf)
        for name, tensor in params.items():
            ratios.setdefault(name, []).append(float(tensor.square().mean()) / spec.target_variance(name))
        spread += [float(t.std(0).mean() / t.std()) for t in params.values() if t[0].numel() >= 64]
    weights = {name: float(np.mean(r)) for name, r in ratios.items() if name.endswith("weight")}
    assert all(0.5 < r < 2.0 for r in weights.values()), weights
    biases = float(np.mean([np.mean(r) for name, r in ratios.items() if name.endswith("bias")]))
    assert 0.5 < biases < 2.0
    # different observations get different main networks from the first step
    assert np.mean(spread) > 0.1  # PyTorch's default CNN init gives ~1e-3
    # a PlainMainNetwork draws from the same targets
    plain = PlainMainNetwork(spec)
    first = plain.layers[0].weight.detach()
    bound = spec.omega_0 / spec.feature_dim
    assert float(first.abs().max()) <= bound and float(first.abs().max()) > 0.8 * bound


@pytest.mark.parametrize(
    ("dynamics", "shape", "resolution"),
    [(DubinsCar(), (100, 100, 30), 0.06), (DoubleIntegrator2D(), (80, 80, 20, 20), 0.075)],
    ids=["dubins_100", "double_integrator_80"],
)
@pytest.mark.parametrize("variant", ["orn", "on"])
def test_paper_observation_sizes(dynamics, shape, resolution, variant):
    rng = np.random.default_rng(3)
    grid = StateGrid.for_costmap(dynamics, shape, resolution)
    spec = MainNetworkSpec.for_state_grid(grid)
    model = CBFModel(ModelConfig(variant, spec))
    sdf = random_sdf(rng, 2, shape[:2], resolution, density=0.05).float()
    states = patch_states(grid, (16, 16)).float()[rng.choice(16 * 16 * math.prod(shape[2:]), 64)]
    h = model(sdf, states.expand(2, -1, -1), robot_origin(shape[:2], resolution), resolution)
    assert h.shape == (2, 64) and torch.isfinite(h).all()
    params = model.emit(sdf)
    assert {k: tuple(v.shape[1:]) for k, v in params.items()} == spec.parameter_shapes()
    assert spec.parameter_shapes()["layers.0.weight"] == (32, dynamics.state_dim + len(dynamics.periodic_dims))


def test_config_round_trips_through_json_and_rebuilds_the_same_model():
    spec = MainNetworkSpec.for_state_grid(DOUBLE_INTEGRATOR, patch=(4, 4), omega_0=20.0)
    config = ModelConfig("on", spec, SMALL)
    rebuilt = ModelConfig.from_dict(json.loads(json.dumps(config.to_dict())))
    assert rebuilt == config
    torch.manual_seed(0)
    model = CBFModel(config)
    clone = CBFModel(rebuilt)
    clone.load_state_dict(model.state_dict())
    sdf = random_sdf(np.random.default_rng(4), 1, (12, 12), 0.1).float()
    states = patch_states(DOUBLE_INTEGRATOR).float()[None]
    origin = robot_origin((12, 12), 0.1)
    torch.testing.assert_close(clone(sdf, states, origin, 0.1), model(sdf, states, origin, 0.1))


def test_bad_configs_name_the_field():
    good = ModelConfig("orn", MainNetworkSpec.for_state_grid(DUBINS, patch=(4, 4))).to_dict()
    with pytest.raises(ModelConfigError, match="variant"):
        ModelConfig.from_dict({**good, "variant": "residual"})
    with pytest.raises(ModelConfigError, match="model.main is missing"):
        ModelConfig.from_dict({"variant": "on"})
    with pytest.raises(ModelConfigError, match=r"unknown keys \['width'\]"):
        ModelConfig.from_dict({**good, "main": {**good["main"], "width": 3}})
    with pytest.raises(ModelConfigError, match="main.scale"):
        ModelConfig.from_dict({**good, "main": {**good["main"], "scale": [1.0, 0.0, 1.0]}})
    with pytest.raises(ModelConfigError, match="main.offset"):
        MainNetworkSpec(3, (False, False, True), (0.0, 0.0), (1.0, 1.0, 1.0))
    with pytest.raises(ModelConfigError, match="hyper.sdf_scale"):
        HyperNetworkConfig(sdf_scale=0.0)


def evaluate_payload(payload, states):
    """The runtime's math in plain numpy: φ, sine layers, output, d̂."""
    columns = []
    for d, periodic in enumerate(payload["input"]["periodic"]):
        x = states[:, d]
        if periodic:
            columns += [np.cos(x), np.sin(x)]
        else:
            columns.append((x - payload["input"]["offset"][d]) * payload["input"]["scale"][d])
    a = np.stack(columns, axis=-1)
    for k, layer in enumerate(payload["layers"]):
        a = a @ np.asarray(layer["weight"]).T + np.asarray(layer["bias"])
        if k < len(payload["layers"]) - 1:
            a = np.sin(a)
    z = a[:, 0]
    if payload["output"] == "linear":
        return z
    sdf = payload["sdf"]
    d_hat, _ = bilinear_numpy(np.asarray(sdf["values"]), sdf["origin"], sdf["resolution"], states[:, :2])
    return d_hat - np.logaddexp(0.0, z)


@pytest.mark.parametrize("grid", [DUBINS, DOUBLE_INTEGRATOR], ids=["dubins", "double_integrator"])
@pytest.mark.parametrize("variant", ["orn", "on"])
def test_payload_evaluated_in_numpy_equals_the_torch_forward(grid, variant):
    rng = np.random.default_rng(5)
    spec = MainNetworkSpec.for_state_grid(grid, patch=(4, 4))
    torch.manual_seed(0)
    model = CBFModel(ModelConfig(variant, spec, SMALL))
    sdf = random_sdf(rng, 1, (12, 12), 0.1).float()
    origin = robot_origin((12, 12), 0.1)
    payload = json.loads(json.dumps(model.to_payload(sdf[0], origin, 0.1, grid.state_names)))
    assert payload["format"] == PAYLOAD_FORMAT and payload["state_names"] == list(grid.state_names)
    assert payload["output"] == ("softplus" if variant == "orn" else "linear")
    assert np.asarray(payload["sdf"]["values"]).shape == (12, 12)
    assert [np.shape(layer["weight"]) for layer in payload["layers"]] == [
        (fan_out, fan_in) for fan_in, fan_out in spec.layer_sizes
    ]
    states = rng.uniform(-0.7, 0.7, size=(200, grid.ndim))  # inside and beyond the costmap
    expected = model(sdf, torch.tensor(states, dtype=torch.float32)[None], origin, 0.1)[0]
    np.testing.assert_allclose(evaluate_payload(payload, states), expected.detach().numpy(), rtol=0, atol=2e-5)
    with pytest.raises(ModelConfigError, match="state_names"):
        model.to_payload(sdf[0], origin, 0.1, ["px", "py"])


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_main_network_s_sine_is_torch_s_sine_and_gradient(dtype):
    x = (torch.randn(4, 300, 8, dtype=dtype) * 20).requires_grad_()
    reference = x.detach().clone().requires_grad_()
    y, y_reference = sine(x), torch.sin(reference)
    tolerance = {"rtol": 0, "atol": 1e-6 if dtype == torch.float32 else 1e-14}
    torch.testing.assert_close(y, y_reference, **tolerance)
    weight = torch.randn_like(y)
    (y * weight).sum().backward()
    (y_reference * weight).sum().backward()
    torch.testing.assert_close(x.grad, reference.grad, **tolerance)
    with torch.no_grad():
        torch.testing.assert_close(sine(x), y_reference.detach(), **tolerance)
    with pytest.raises(RuntimeError):  # a second derivative would silently miss d cos / dx
        (gradient,) = torch.autograd.grad(sine(x).sum(), x, create_graph=True)
        gradient.sum().backward()


def test_bf16_training_precision_reaches_the_cnn_only_and_only_in_training():
    rng = np.random.default_rng(5)
    spec = MainNetworkSpec.for_state_grid(DUBINS, patch=(4, 4))
    torch.manual_seed(0)
    model = CBFModel(ModelConfig("orn", spec, SMALL))
    sdf = random_sdf(rng, 3, (12, 12), 0.1).float()
    full = {k: v.detach() for k, v in model.emit(sdf).items()}  # train mode, float32
    dtypes: list[torch.dtype] = []
    model.hypernetwork.encoder[0].register_forward_hook(lambda module, args, out: dtypes.append(out.dtype))
    model.hypernetwork.training_precision = "bf16"
    with torch.no_grad():  # no_grad leaves the mode, hence the precision, as it is
        reduced = model.emit(sdf)
    assert dtypes == [torch.bfloat16]
    for name, tensor in reduced.items():
        assert tensor.dtype == torch.float32, name  # Θ stays float32
        assert float((tensor - full[name]).norm() / full[name].norm()) < 0.05, name
    model.eval()
    evaluated = model.emit(sdf)
    assert dtypes[-1] == torch.float32
    for name, tensor in evaluated.items():
        torch.testing.assert_close(tensor, full[name], rtol=0, atol=1e-6)
