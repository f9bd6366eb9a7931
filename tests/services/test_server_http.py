"""The server as a client sees it over real HTTP: endpoints, fields, and a 4xx with a JSON error that says
what was expected for every client mistake; the server keeps serving after each."""

import io
import json
import socket

import httpx
import numpy as np
import pytest

from orncbf.occupancy_codecs import ros_message
from tests.services.conftest import BODY_LIMIT
from tests.services.servers import RESOLUTION, SHAPE


def grid(seed=0):
    occupancy = np.zeros(SHAPE, dtype=bool)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        ix, iy = rng.integers(0, SHAPE[0] - 4), rng.integers(0, SHAPE[1] - 4)
        occupancy[ix : ix + 4, iy : iy + 3] = True
    return occupancy


def grid_json(occupancy=None, resolution=RESOLUTION):
    occupancy = np.asarray(grid() if occupancy is None else occupancy)
    cells = occupancy.astype(int) if occupancy.dtype == bool else occupancy
    return {"occupancy": cells.tolist(), "resolution": resolution}


def npy_bytes(array):
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=array.dtype == object)
    return buffer.getvalue()


def assert_error(response, status, field=None, mentions=()):
    assert response.status_code == status, response.text[:300]
    assert response.headers["content-type"].startswith("application/json")
    error = response.json()["error"]
    assert set(error) == {"code", "message", "field", "expected"} and error["message"]
    if field is not None:
        assert error["field"] == field, error
    for word in mentions:
        assert word in error["message"] + (error["expected"] or ""), error
    return error


def test_health_readiness_and_model_description(http, checkpoint):
    assert http.get("/healthz").json() == {"status": "ok"}
    ready = http.get("/readyz").json()
    manifest = json.loads((checkpoint / "manifest.json").read_text())
    assert ready == {"status": "ready", "checkpoint": manifest["manifest_sha256"], "detail": None}
    info = http.get("/v1/model").json()
    assert info["checkpoint"]["id"] == manifest["manifest_sha256"] and info["checkpoint"]["untrained"] is True
    assert info["variant"] == "orn" and info["dynamics"]["name"] == "dubins_car"
    assert info["dynamics"]["state_names"] == ["px", "py", "theta"] and info["dynamics"]["control_names"] == ["omega"]
    assert info["observation"]["shape"] == list(SHAPE) and info["observation"]["resolution"] == RESOLUTION
    assert info["grid_policy"] == {"occupied_threshold": 50, "unknown_cells": "occupied", "png_threshold": 0.5}
    assert info["limits"]["max_body_bytes"] == BODY_LIMIT and info["limits"]["max_batch"] == 4


def test_weights_response_is_a_runtime_payload_with_sdf_checkpoint_and_frame(http):
    answer = http.post("/v1/weights", json=grid_json())
    assert answer.status_code == 200 and answer.headers["content-type"] == "application/json"
    payload = answer.json()
    assert payload["format"] == "orncbf.main_network/v1" and payload["variant"] == "orn"
    assert payload["activation"] == "sine" and payload["output"] == "softplus"
    assert [np.shape(layer["weight"]) for layer in payload["layers"]] == [(16, 4), (16, 16), (8, 16), (1, 8)]
    assert np.shape(payload["sdf"]["values"]) == SHAPE and payload["sdf"]["resolution"] == RESOLUTION
    assert payload["sdf"]["origin"] == [-SHAPE[0] * RESOLUTION / 2, -SHAPE[1] * RESOLUTION / 2]
    assert payload["checkpoint"] == http.get("/readyz").json()["checkpoint"]
    assert payload["frame"] == {"frame_id": "robot", "grid_centre": [0.0, 0.0]}


def test_every_upload_form_gives_the_same_weights(http):
    occupancy = grid(3)
    reference = http.post("/v1/weights", json=grid_json(occupancy)).json()
    image = io.BytesIO()
    from PIL import Image

    Image.fromarray(np.where(occupancy[:, ::-1].T, 0, 255).astype(np.uint8)).save(image, "PNG")  # rows top-down
    uploads = [
        dict(content=npy_bytes(occupancy), headers={"content-type": "application/x-npy"}),
        dict(content=npy_bytes(occupancy.astype(np.float32)), headers={"content-type": "application/octet-stream"}),
        dict(content=image.getvalue(), headers={"content-type": "image/png"}),
        dict(files={"file": ("grid.npy", npy_bytes(occupancy.astype(np.int64)))}),
        dict(files={"file": ("grid.png", image.getvalue(), "image/png")}),
    ]
    for upload in uploads:
        answer = http.post("/v1/weights", params={"resolution": RESOLUTION}, **upload)
        assert answer.status_code == 200, answer.text
        assert answer.json()["layers"] == reference["layers"] and answer.json()["sdf"] == reference["sdf"]
    form = http.post(
        "/v1/weights", data={"resolution": str(RESOLUTION)}, files={"file": ("g.npy", npy_bytes(occupancy))}
    )
    assert form.status_code == 200 and form.json()["layers"] == reference["layers"]


def test_ros_grid_payload_lives_in_the_grids_frame(http):
    occupancy = grid(4)
    message = ros_message(occupancy, RESOLUTION, origin=(10.0, -2.0), frame_id="odom")
    payload = http.post("/v1/weights", json=message).json()
    centre = [10.0 + SHAPE[0] * RESOLUTION / 2, -2.0 + SHAPE[1] * RESOLUTION / 2]
    assert payload["frame"] == {"frame_id": "odom", "grid_centre": centre}
    assert payload["sdf"]["origin"] == [10.0, -2.0]
    robot = http.post("/v1/weights", json=grid_json(occupancy)).json()
    assert payload["sdf"]["values"] == robot["sdf"]["values"] and payload["layers"] == robot["layers"]
    np.testing.assert_allclose(np.subtract(payload["input"]["offset"], robot["input"]["offset"]), [*centre, 0.0])


def test_batch_answers_each_grid_in_order(http):
    grids = [grid_json(grid(k)) for k in range(3)]
    items = http.post("/v1/weights/batch", json={"grids": grids}).json()["items"]
    singles = [http.post("/v1/weights", json=g).json() for g in grids]
    assert [item["layers"] for item in items] == [single["layers"] for single in singles]
    assert items[0]["layers"] != items[1]["layers"]  # the weights depend on the grid


def test_evaluate_gives_h_and_gradient_per_state(http):
    states = [[0.1, -0.2, 0.3], [1.0, 0.5, -2.0], [-2.5, 2.0, 3.0]]
    answer = http.post("/v1/evaluate", json={"grid": grid_json(), "states": states}).json()
    assert answer["state_names"] == ["px", "py", "theta"] and len(answer["h"]) == 3
    assert np.shape(answer["gradient"]) == (3, 3) and np.all(np.isfinite(answer["gradient"]))


@pytest.mark.parametrize(
    "body, field, mentions",
    [
        (grid_json(np.zeros((10, 10), dtype=int)), "occupancy", ["10x10", "24x20"]),
        (grid_json(resolution=0.1), "resolution", ["0.1", "0.25"]),
        (grid_json(np.full(SHAPE, 0.5)), "occupancy", ["0.5", "0 (free) or 1"]),
        ({"occupancy": [[0, 1], [1]], "resolution": 0.25}, "occupancy[1]", []),  # ragged below 2 columns
        ({"occupancy": [[0, 1, 0], [1, 0]], "resolution": 0.25}, "occupancy", ["rectangular"]),
        ({"occupancy": grid_json()["occupancy"]}, "resolution", ["required"]),
        ({**grid_json(), "extra": 1}, "extra", []),
        ({"occupancy": "zeros", "resolution": 0.25}, "occupancy", []),
        ([1, 2, 3], None, ["occupancy, resolution"]),
    ],
)
def test_bad_json_grids_are_422_naming_the_field(http, body, field, mentions):
    assert_error(http.post("/v1/weights", json=body), 422, field, mentions)


# Just outside the relative tolerance (1e-6) on either side, and inside it: a model trained at
# 0.25 m/cell must refuse a grid 0.001 % coarser, whatever route the grid arrives by.
@pytest.mark.parametrize("factor", [1 + 1e-5, 1 - 1e-5])
def test_a_resolution_just_outside_the_tolerance_is_422(http, factor):
    resolution = RESOLUTION * factor
    assert_error(http.post("/v1/weights", json=grid_json(resolution=resolution)), 422, "resolution")
    ros = ros_message(grid(), resolution)
    assert_error(http.post("/v1/weights", json=ros), 422, "info.resolution")
    upload = http.post("/v1/weights", params={"resolution": resolution}, content=npy_bytes(grid()),
                       headers={"content-type": "application/x-npy"})  # fmt: skip
    assert_error(upload, 422, "resolution")
    assert http.post("/v1/weights", json=grid_json(resolution=RESOLUTION * (1 + 1e-8))).status_code == 200


def test_nan_and_infinity_are_refused(http):
    text = json.dumps(grid_json()).replace("0]", "NaN]", 1)
    assert_error(http.post("/v1/weights", content=text, headers={"content-type": "application/json"}), 422)
    text = json.dumps(grid_json()).replace('"resolution": 0.25', '"resolution": Infinity')
    assert_error(http.post("/v1/weights", content=text, headers={"content-type": "application/json"}), 422)
    states = '{"grid": ' + json.dumps(grid_json()) + ', "states": [[0.0, NaN, 1.0]]}'
    assert_error(http.post("/v1/evaluate", content=states, headers={"content-type": "application/json"}), 422)


@pytest.mark.parametrize(
    "content, content_type, status, mentions",
    [
        (b"", "application/json", 400, ["empty"]),
        (b'{"occupancy": [[0, 1', "application/json", 400, ["JSON"]),
        (b"\x93NUMPY\x01\x00garbage", "application/x-npy", 422, [".npy"]),
        (npy_bytes(np.zeros(SHAPE, dtype=bool))[:-7], "application/x-npy", 422, ["header promises"]),
        (npy_bytes(np.zeros((5, 5), dtype=bool)), "application/x-npy", 422, ["(5, 5)", "24x20"]),
        (npy_bytes(np.zeros(SHAPE, dtype=object)), "application/x-npy", 422, ["object", "unpickled"]),
        (npy_bytes(np.full(SHAPE, np.nan)), "application/x-npy", 422, ["nan"]),
        (npy_bytes(np.zeros((*SHAPE, 2), dtype=bool)), "application/x-npy", 422, ["24x20"]),
        (b"\x89PNG\r\n\x1a\n" + b"\x00" * 40, "image/png", 422, ["PNG"]),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR\x00\x01\x00\x00\x00\x01\x00\x00", "image/png", 422, ["65536x65536"]),
        (b"just some bytes", "application/octet-stream", 415, [".npy", ".png"]),
        (b"occupancy", "text/plain", 415, ["application/json"]),
        (b"\x00\x01", "", 415, ["(none)"]),
    ],
)
def test_bad_bodies_are_4xx_with_what_was_expected(http, content, content_type, status, mentions):
    headers = {"content-type": content_type} if content_type else {}
    params = {} if content_type == "application/json" else {"resolution": RESOLUTION}
    response = http.post("/v1/weights", params=params, content=content, headers=headers)
    assert_error(response, status, mentions=mentions)
    assert http.get("/healthz").status_code == 200


def test_uploads_without_resolution_and_json_with_one_are_refused(http):
    upload = npy_bytes(grid())
    error = assert_error(
        http.post("/v1/weights", content=upload, headers={"content-type": "application/x-npy"}), 422, "resolution"
    )
    assert "0.25" in error["expected"]
    assert_error(http.post("/v1/weights", params={"resolution": 0.25}, json=grid_json()), 422, "resolution")
    assert_error(http.post("/v1/weights", params={"resolution": -1}, content=upload), 422, "resolution")
    no_file = http.post("/v1/weights", data={"resolution": "0.25"}, files={"other": ("x.npy", upload)})
    assert_error(no_file, 422, "file")
    bad_form = http.post("/v1/weights", data={"resolution": "fast"}, files={"file": ("x.npy", upload)})
    assert_error(bad_form, 422, "resolution", ["fast"])
    broken = http.post("/v1/weights", content=b"--x\r\nnonsense", headers={"content-type": "multipart/form-data"})
    assert_error(broken, 400)


def test_states_of_the_wrong_dimension_are_422(http):
    body = {"grid": grid_json(), "states": [[0.0, 0.0, 0.0], [1.0, 2.0]]}
    error = assert_error(http.post("/v1/evaluate", json=body), 422, "states[1]", ["px", "py", "theta"])
    assert error["code"] == "invalid_states"
    assert_error(http.post("/v1/evaluate", json={"grid": grid_json(), "states": []}), 422, "states")
    assert_error(
        http.post("/v1/evaluate", json={"grid": grid_json(), "states": [[1.0, "a", 2.0]]}), 422, "states[0][1]"
    )


def test_grid_errors_inside_batches_and_evaluate_name_their_place(http):
    grids = [grid_json(), grid_json(resolution=0.5)]
    assert_error(http.post("/v1/weights/batch", json={"grids": grids}), 422, "grids[1].resolution")
    too_many = {"grids": [grid_json()] * 5}
    assert_error(http.post("/v1/weights/batch", json=too_many), 422, "grids", ["at most 4"])
    max_states = http.get("/v1/model").json()["limits"]["max_states"]
    states = {"grid": grid_json(), "states": [[0.0, 0.0, 0.0]] * (max_states + 1)}
    error = assert_error(http.post("/v1/evaluate", json=states), 422, "states", [f"at most {max_states}"])
    assert "ORNCBF_MAX_STATES" in error["expected"]
    ros = ros_message(grid(), RESOLUTION)
    ros["data"][7] = 101
    assert_error(http.post("/v1/evaluate", json={"grid": ros, "states": [[0, 0, 0]]}), 422, "grid.data[7]")


def test_ros_grids_with_bad_layout_are_422(http):
    message = ros_message(grid(), RESOLUTION)
    short = {**message, "data": message["data"][:-1]}
    assert_error(http.post("/v1/weights", json=short), 422, "data", [str(SHAPE[0] * SHAPE[1])])
    turned = json.loads(json.dumps(message))
    turned["info"]["origin"]["orientation"] = {"x": 0.0, "y": 0.0, "z": 0.7071, "w": 0.7071}
    assert_error(http.post("/v1/weights", json=turned), 422, "info.origin.orientation", ["axis-aligned"])
    transposed = json.loads(json.dumps(message))
    transposed["info"]["width"], transposed["info"]["height"] = SHAPE[1], SHAPE[0]
    assert_error(http.post("/v1/weights", json=transposed), 422, "info.width", ["20x24", "24x20"])


def test_wrong_methods_paths_and_content_types_on_every_endpoint(http):
    assert_error(http.get("/v1/weights"), 405)
    assert_error(http.get("/v1/nothing"), 404)
    for path in ("/v1/weights/batch", "/v1/evaluate"):
        assert_error(http.post(path, content=b"x", headers={"content-type": "image/png"}), 415, "Content-Type")


def test_declared_oversized_body_is_413_before_it_is_read(server):
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as connection:
        request = (
            "POST /v1/weights HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {10**12}\r\n\r\n"
        )
        connection.sendall(request.encode())  # no body follows: the answer cannot depend on reading it
        received = b""
        while chunk := connection.recv(65536):  # the server closes the connection after its answer
            received += chunk
        answer = received.decode()
    head, _, body = answer.partition("\r\n\r\n")
    assert head.startswith("HTTP/1.1 413")
    assert json.loads(body)["error"]["code"] == "payload_too_large" and str(BODY_LIMIT) in body


def test_chunked_oversized_body_is_413(http):
    def chunks():
        for _ in range(BODY_LIMIT // 4096 + 4):
            yield b" " * 4096

    response = http.post("/v1/weights", content=chunks(), headers={"content-type": "application/json"})
    assert_error(response, 413, mentions=[str(BODY_LIMIT)])
    assert http.get("/healthz").status_code == 200


def test_body_just_below_the_limit_is_read(http):
    padded = json.dumps(grid_json()).encode()
    padded += b" " * (BODY_LIMIT - len(padded))
    assert http.post("/v1/weights", content=padded, headers={"content-type": "application/json"}).status_code == 200


def metric(text, name, **labels):
    wanted = ",".join(f'{k}="{v}"' for k, v in labels.items())
    for line in text.splitlines():
        if line.startswith(f"{name}{{{wanted}}}") or (not labels and line.startswith(f"{name} ")):
            return float(line.rsplit(" ", 1)[1])
    return 0.0


def test_prometheus_counters_and_latencies_move(http):
    before = http.get("/metrics").text
    http.post("/v1/weights", json=grid_json())
    http.post("/v1/weights", content=b"x", headers={"content-type": "text/plain"})
    http.get("/v1/not-a-route")
    after = http.get("/metrics")
    assert after.headers["content-type"].startswith("text/plain")
    text = after.text

    def moved(name, **labels):
        return metric(text, name, **labels) - metric(before, name, **labels)

    assert moved("orncbf_http_requests_total", method="POST", route="/v1/weights", status="200") == 1
    assert moved("orncbf_http_requests_total", method="POST", route="/v1/weights", status="415") == 1
    assert moved("orncbf_http_requests_total", method="GET", route="unmatched", status="404") == 1
    assert moved("orncbf_http_request_duration_seconds_count", method="POST", route="/v1/weights") == 2
    assert moved("orncbf_model_inference_seconds_count", endpoint="weights") == 1
    assert moved("orncbf_grids_total", input="json") == 1
    assert metric(text, "orncbf_model_inference_seconds_sum", endpoint="weights") > 0


def test_docs_and_openapi_describe_every_endpoint(http):
    document = http.get("/openapi.json").json()
    paths = document["paths"]
    assert {"/healthz", "/readyz", "/metrics", "/v1/model", "/v1/weights", "/v1/weights/batch", "/v1/evaluate"} <= set(
        paths
    )
    content = paths["/v1/weights"]["post"]["requestBody"]["content"]
    assert {"application/json", "application/x-npy", "image/png", "multipart/form-data"} <= set(content)
    assert {"OccupancyGrid", "RosOccupancyGrid", "EvaluateRequest", "ErrorResponse"} <= set(
        document["components"]["schemas"]
    )
    assert http.get("/docs").status_code == 200


def test_server_survives_all_of_the_above(server, http):
    assert server.alive() and http.get("/readyz").status_code == 200
    with httpx.Client(base_url=server.url) as other:
        assert other.post("/v1/weights", json=grid_json()).status_code == 200
