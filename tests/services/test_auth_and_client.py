"""Bearer auth on and off, and `orncbf.client` against the real servers (runtime objects back, errors typed);
the evaluation sends the token it is given, which `orncbf evaluate` reads from the environment."""

import argparse
import subprocess
import sys

import httpx
import numpy as np
import pytest

from orncbf.client import ModelClient, ServerError
from orncbf.occupancy_codecs import ros_message
from orncbf.runtime import MainNetwork
from tests.services.conftest import TOKEN
from tests.services.servers import REPOSITORY, RESOLUTION, SHAPE

EMPTY = np.zeros(SHAPE, dtype=bool)
GRID = {"occupancy": EMPTY.astype(int).tolist(), "resolution": RESOLUTION}


@pytest.mark.parametrize(
    "headers",
    [{}, {"Authorization": "Bearer wrong"}, {"Authorization": f"Basic {TOKEN}"}, {"Authorization": TOKEN}],
    ids=["none", "wrong-token", "basic-scheme", "no-scheme"],
)
def test_auth_server_refuses_v1_without_the_token(auth_server, headers):
    with httpx.Client(base_url=auth_server.url, headers=headers) as http:
        for response in (http.get("/v1/model"), http.post("/v1/weights", json=GRID)):
            assert response.status_code == 401
            assert response.headers["www-authenticate"] == "Bearer"
            assert response.json()["error"]["field"] == "Authorization"
        assert http.get("/healthz").status_code == 200 and http.get("/readyz").status_code == 200
        assert http.get("/metrics").status_code == 200  # probes and scrapers stay open


def test_auth_server_answers_with_the_token(auth_server):
    with httpx.Client(base_url=auth_server.url, headers={"Authorization": f"Bearer {TOKEN}"}) as http:
        assert http.get("/v1/model").json()["dynamics"]["name"] == "double_integrator_2d"
        assert http.post("/v1/weights", json=GRID).status_code == 200


def test_server_without_token_needs_no_auth_header(server):
    with httpx.Client(base_url=server.url) as http:
        assert http.get("/v1/model").status_code == 200
        assert http.get("/v1/model", headers={"Authorization": "Bearer anything"}).status_code == 200


def test_client_returns_runtime_networks_for_every_form(server, tmp_path):
    occupancy = EMPTY.copy()
    occupancy[3:9, 4:7] = True
    np.save(tmp_path / "grid.npy", occupancy)
    with ModelClient(server.url) as client:
        assert client.healthy() and client.ready()
        assert client.model_info()["observation"]["shape"] == list(SHAPE)
        network = client.weights(occupancy, RESOLUTION)
        assert isinstance(network, MainNetwork) and network.state_names == ("px", "py", "theta")
        from_file = client.weights_file(tmp_path / "grid.npy", RESOLUTION)
        batch = client.weights_batch([occupancy, EMPTY], RESOLUTION)
        states = np.array([[0.2, 0.1, 0.5], [-1.0, 1.5, 2.0]])
        h, _ = network.value_and_gradient(states)
        np.testing.assert_array_equal(from_file.value(states), h)
        np.testing.assert_array_equal(batch[0].value(states), h)
        assert not np.array_equal(batch[1].value(states), h)
        ros = client.weights(ros_message(occupancy, RESOLUTION, origin=(-3.0, -2.5)))  # centred: the robot frame
        np.testing.assert_allclose(ros.value(states), h, atol=1e-12)


def test_client_raises_server_errors_with_field_and_expectation(server, auth_server):
    with ModelClient(server.url) as client:
        with pytest.raises(ServerError) as refused:
            client.weights(np.zeros((5, 5), dtype=bool), RESOLUTION)
        assert refused.value.status == 422 and refused.value.code == "invalid_grid"
        assert refused.value.field == "occupancy" and "24x20" in refused.value.expected
        with pytest.raises(ServerError, match="states"):
            client.evaluate(EMPTY, [[0.0, 0.0]], RESOLUTION)
        with pytest.raises(ValueError, match="resolution"):
            client.weights(EMPTY)
    with ModelClient(auth_server.url) as client, pytest.raises(ServerError) as refused:
        client.model_info()
    assert refused.value.status == 401


def test_evaluation_sends_the_token_it_is_given_and_the_command_line_reads_it(auth_server, monkeypatch):
    from orncbf.evaluation import Evaluation, LearnedSource
    from pipelines.evaluation.cli import learned_sources
    from schemas.evaluation import parse_evaluation_spec

    spec = parse_evaluation_spec(
        {"dynamics": {"name": "double_integrator_2d"}, "time_limit": 0.5, "sets": [{"name": "a", "count": 1}],
         "filters": ["on"]}
    )  # fmt: skip
    monkeypatch.delenv("ORNCBF_AUTH_TOKEN", raising=False)
    with pytest.raises(ServerError) as refused:
        Evaluation(spec, learned_sources(argparse.Namespace(checkpoint=[], server=[auth_server.url])))
    assert refused.value.status == 401
    monkeypatch.setenv("ORNCBF_AUTH_TOKEN", TOKEN)
    sources = learned_sources(argparse.Namespace(checkpoint=[], server=[auth_server.url]))
    assert sources["on"] == LearnedSource(auth_server.url, server=True, token=TOKEN)
    assert TOKEN not in repr(sources["on"])  # nor in a log line that prints the source
    monkeypatch.delenv("ORNCBF_AUTH_TOKEN")  # the library reads no environment: the source carries it
    evaluation = Evaluation(spec, sources)
    run = evaluation.run("a", 0, "on")  # /v1/model, then /v1/weights per observation
    evaluation.plugins["on"].filter.payloads.close()
    assert run["record"]["h_min"] is not None


ROBOT_SCRIPT = """
import importlib.abc, sys

BLOCKED = {"torch", "jax", "jaxlib", "ray", "scipy", "pydantic", "fastapi", "starlette"}

class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.partition(".")[0] in BLOCKED:
            raise ImportError(f"{name} is blocked: the client runs on the robot without it")

sys.meta_path.insert(0, Blocker())
import numpy as np
from orncbf.client import ModelClient
from orncbf.dynamics import DubinsCar
from orncbf.runtime import SafetyFilter

with ModelClient(sys.argv[1]) as client:
    network = client.weights(np.zeros((24, 20), dtype=bool), 0.25)
u, info = SafetyFilter(DubinsCar(), network, alpha=2.6)(np.zeros(3), np.array([0.3]))
assert u.shape == (1,) and np.isfinite(info["h"])
print("client ok")
"""


def test_client_and_filter_run_without_torch_scipy_or_pydantic(server):
    command = [sys.executable, "-c", ROBOT_SCRIPT, server.url]
    done = subprocess.run(command, cwd=REPOSITORY, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.strip() == "client ok", done.stderr[-2000:]
