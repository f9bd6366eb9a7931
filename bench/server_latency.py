"""Model-server latency and throughput for the paper's 100×100 grid, against calling the model in-process.

The model is an untrained Dubins `CBFModel` of the paper's size (default hypernetwork,
main network 32-32-32-16-16-16-8-8-8) written through the checkpoint API; its weights
do not change the cost. Figures, each over the same random 100×100 disc fields at 0.06 m:

* in-process, model: SDF + hypernetwork + payload extraction (`CBFModel.to_payload`,
  torch inference mode), the work a grid costs without any HTTP or JSON;
* in-process, service: `ModelService.weights_json` on the request's JSON bytes, i.e.
  everything the server does for a request except the HTTP layer (JSON parsing and
  validation, the SDF, the model, the response's JSON);
* HTTP, sequential: one keep-alive client, POST /v1/weights (JSON body, and a .npy body)
  to `orncbf serve` with one uvicorn worker on 127.0.0.1, p50/p99;
* HTTP, under load: a separate process runs `--clients` concurrent clients for
  `--seconds` (asyncio + httpx, bounded: each waits for its answer before sending
  again); throughput, p50/p99, and the error count, which must be 0.

Ratios HTTP / in-process make the HTTP overhead visible. Loopback traffic only.

    python bench/server_latency.py
    python bench/server_latency.py --requests 300 --clients 16 --seconds 30
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPOSITORY = Path(__file__).resolve().parents[1]
CELLS, RESOLUTION = 100, 0.06


def disc_field(rng: np.random.Generator, discs: int = 12) -> np.ndarray:
    centres = (np.arange(CELLS) - (CELLS - 1) / 2) * RESOLUTION
    x, y = np.meshgrid(centres, centres, indexing="ij")
    occupancy = np.zeros((CELLS, CELLS), dtype=bool)
    for cx, cy, radius in zip(*rng.uniform(-2.5, 2.5, (2, discs)), rng.uniform(0.2, 0.5, discs), strict=True):
        occupancy |= np.hypot(x - cx, y - cy) <= radius
    return occupancy


def percentiles(seconds: list[float]) -> dict[str, float]:
    ms = sorted(1e3 * s for s in seconds)
    return {
        "p50": statistics.median(ms),
        "p99": ms[min(len(ms) - 1, round(0.99 * (len(ms) - 1)))],
        "mean": statistics.fmean(ms),
        "n": len(ms),
    }


def timed(call: Any, arguments: list[Any]) -> list[float]:
    times = []
    for argument in arguments:
        began = time.perf_counter()
        call(argument)
        times.append(time.perf_counter() - began)
    return times


# --- load generator (runs in its own process) -----------------------------------------


async def _load(url: str, bodies: list[bytes], clients: int, seconds: float) -> dict[str, Any]:
    import httpx

    latencies: list[float] = []
    errors: dict[str, int] = {}
    deadline = time.perf_counter() + seconds
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)

    async def client(index: int, http: httpx.AsyncClient) -> None:
        k = index
        while time.perf_counter() < deadline:
            began = time.perf_counter()
            try:
                response = await http.post(
                    "/v1/weights", content=bodies[k % len(bodies)], headers={"content-type": "application/json"}
                )
                if response.status_code == 200 and response.content.startswith(b'{"format"'):
                    latencies.append(time.perf_counter() - began)
                else:
                    errors[str(response.status_code)] = errors.get(str(response.status_code), 0) + 1
            except httpx.HTTPError as error:
                errors[type(error).__name__] = errors.get(type(error).__name__, 0) + 1
            k += clients

    began = time.perf_counter()
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=60.0) as http:
        await asyncio.gather(*(client(i, http) for i in range(clients)))
    elapsed = time.perf_counter() - began
    return {"requests": len(latencies), "errors": errors, "elapsed": elapsed, "latencies": latencies}


def run_load(url: str, bodies_path: str, clients: int, seconds: float) -> None:
    bodies = [body.encode() for body in json.loads(Path(bodies_path).read_text())]
    result = asyncio.run(_load(url, bodies, clients, seconds))
    print(json.dumps(result))


# --- the benchmark ---------------------------------------------------------------------


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--requests", type=int, default=200, help="sequential requests (and in-process calls)")
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0, help="duration of the concurrent load (<= 30)")
    parser.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads, server and in-process")
    parser.add_argument("--inference-threads", type=int, default=2, help="the server's CPU-work pool")
    parser.add_argument("--load", nargs=2, metavar=("URL", "BODIES"), help=argparse.SUPPRESS)  # the load process
    args = parser.parse_args()
    if args.load:
        run_load(args.load[0], args.load[1], args.clients, args.seconds)
        return
    if not 0 < args.seconds <= 30:
        parser.error(f"--seconds must be in (0, 30], got {args.seconds}")

    import httpx
    import torch

    from orncbf.checkpoints.load import load_checkpoint
    from services.model_server.metrics import Metrics
    from services.model_server.service import ModelService
    from services.model_server.settings import ServerSettings
    from tests.orncbf.untrained_checkpoints import write_untrained_checkpoint

    torch.set_num_threads(args.torch_threads)
    rng = np.random.default_rng(0)
    grids = [disc_field(rng) for _ in range(20)]
    bodies = [json.dumps({"occupancy": g.astype(int).tolist(), "resolution": RESOLUTION}) for g in grids]
    npy_bodies = []
    for g in grids:
        buffer = io.BytesIO()
        np.save(buffer, g)
        npy_bodies.append(buffer.getvalue())
    order = [k % len(grids) for k in range(args.requests)]

    with tempfile.TemporaryDirectory() as scratch:
        checkpoint = write_untrained_checkpoint(Path(scratch) / "dubins-100")
        model = load_checkpoint(checkpoint).model
        settings = ServerSettings(torch_threads=args.torch_threads, inference_threads=1)
        service = ModelService(load_checkpoint(checkpoint), settings, Metrics())

        from orncbf.sdf import signed_distance

        origin = (-CELLS * RESOLUTION / 2, -CELLS * RESOLUTION / 2)

        def model_only(k: int) -> None:
            with torch.inference_mode():
                model.to_payload(signed_distance(grids[k], RESOLUTION), origin, RESOLUTION, ("px", "py", "theta"))

        for k in range(5):
            model_only(k)
            service.weights_json(bodies[k].encode(), None)
        in_model = percentiles(timed(model_only, order))
        encoded = [b.encode() for b in bodies]
        in_service = percentiles(timed(lambda k: service.weights_json(encoded[k], None), order))
        response_bytes = len(service.weights_json(encoded[0], None))
        service.close()

        port = _free_port()
        env = {
            **os.environ,
            "ORNCBF_TORCH_THREADS": str(args.torch_threads),
            "ORNCBF_INFERENCE_THREADS": str(args.inference_threads),
        }
        server = subprocess.Popen(
            [sys.executable, "-m", "orncbf_cli", "serve", "--checkpoint", str(checkpoint), "--port", str(port),
             "--log-level", "warning"],
            cwd=REPOSITORY, env=env, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        url = f"http://127.0.0.1:{port}"
        try:
            _wait_ready(url, server)
            with httpx.Client(base_url=url, timeout=60.0) as http:
                for k in range(5):
                    http.post("/v1/weights", content=bodies[k], headers={"content-type": "application/json"})

                def over_http(k: int) -> None:
                    response = http.post("/v1/weights", content=bodies[k], headers={"content-type": "application/json"})
                    assert response.status_code == 200, response.text[:200]

                def npy_over_http(k: int) -> None:
                    response = http.post(
                        "/v1/weights",
                        content=npy_bodies[k],
                        params={"resolution": RESOLUTION},
                        headers={"content-type": "application/x-npy"},
                    )
                    assert response.status_code == 200, response.text[:200]

                sequential = percentiles(timed(over_http, order))
                sequential_npy = percentiles(timed(npy_over_http, order))
            bodies_path = Path(scratch) / "bodies.json"
            bodies_path.write_text(json.dumps(bodies))
            load_process = subprocess.run(
                [sys.executable, __file__, "--load", url, str(bodies_path), "--clients", str(args.clients),
                 "--seconds", str(args.seconds)],
                cwd=REPOSITORY, capture_output=True, text=True, timeout=args.seconds + 120,
            )  # fmt: skip
            if load_process.returncode != 0:
                raise RuntimeError(f"the load process failed: {load_process.stderr[-2000:]}")
            load = json.loads(load_process.stdout)
            metrics = httpx.get(f"{url}/metrics").text
        finally:
            server.terminate()
            server.wait(timeout=30)

    under_load = percentiles(load["latencies"]) if load["latencies"] else {"p50": float("nan"), "p99": float("nan")}
    throughput = load["requests"] / load["elapsed"]
    inference_sum = _metric(metrics, 'orncbf_model_inference_seconds_sum{endpoint="weights"}')
    inference_count = _metric(metrics, 'orncbf_model_inference_seconds_count{endpoint="weights"}')

    print(f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
          f"torch {torch.__version__}, torch threads {args.torch_threads}, "
          f"server pool {args.inference_threads} threads, 1 uvicorn worker")  # fmt: skip
    print(f"grid: {CELLS}x{CELLS} at {RESOLUTION} m, Dubins, paper-size untrained model; "
          f"request {len(bodies[0]) / 1024:.0f} KiB JSON / {len(npy_bodies[0]) / 1024:.0f} KiB npy, "
          f"response {response_bytes / 1024:.0f} KiB")  # fmt: skip
    print()
    print(f"{'':40s} {'p50 ms':>9s} {'p99 ms':>9s} {'p50 / model':>12s} {'p50 / service':>14s}")
    rows = [
        ("in-process: model (SDF + to_payload)", in_model),
        ("in-process: service (JSON in -> JSON out)", in_service),
        ("HTTP /v1/weights, JSON body, 1 client", sequential),
        ("HTTP /v1/weights, .npy body, 1 client", sequential_npy),
        (f"HTTP under load, {args.clients} clients", under_load),
    ]
    for name, figures in rows:
        print(
            f"{name:40s} {figures['p50']:9.2f} {figures['p99']:9.2f} {figures['p50'] / in_model['p50']:12.2f} "
            f"{figures['p50'] / in_service['p50']:14.2f}"
        )
    print()
    print(f"load: {load['requests']} requests in {load['elapsed']:.1f} s from a separate process = "
          f"{throughput:.1f} req/s; errors: {sum(load['errors'].values())} {load['errors'] or ''}")  # fmt: skip
    print(f"in-process service rate, one thread: {1e3 / in_service['mean']:.1f} req/s; "
          f"server-side model inference (Prometheus): {1e3 * inference_sum / max(inference_count, 1):.2f} ms mean "
          f"over {inference_count:.0f} grids")  # fmt: skip
    if load["errors"]:
        sys.exit(1)


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _wait_ready(url: str, server: subprocess.Popen[str]) -> None:
    import httpx

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError(f"orncbf serve exited: {server.stderr.read() if server.stderr else ''}")
        try:
            if httpx.get(f"{url}/readyz", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    raise RuntimeError("orncbf serve did not become ready")


def _metric(text: str, name: str) -> float:
    for line in text.splitlines():
        if line.startswith(name + " "):
            return float(line.split()[-1])
    return 0.0


if __name__ == "__main__":
    main()
