"""The model server's peak resident memory under concurrent load, valid and oversized bodies mixed.

`orncbf serve` (one uvicorn worker, 127.0.0.1 only) serves an untrained checkpoint of the
paper's size (100×100 grids at 0.06 m); `--clients` concurrent clients post, for
`--seconds`, valid grids and, every other request, a wrong-shaped 700×700 grid (~1 MB of
JSON, the memory-amplification case of issue 13 item 7). The server's RSS after warm-up
and its peak (VmHWM from /proc) are printed with the status counts and the machine's load.

    nice -n 15 python bench/server_memory.py --clients 16 --seconds 20
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

REPOSITORY = Path(__file__).resolve().parents[1]
CELLS, RESOLUTION, WRONG_CELLS = 100, 0.06, 700


def rss_mib(pid: int, field: str) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(f"{field}:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError(f"{field} not in /proc/{pid}/status")


async def load(url: str, clients: int, seconds: float) -> Counter[int]:
    import httpx

    rng = np.random.default_rng(0)
    valid = json.dumps({"occupancy": (rng.random((CELLS, CELLS)) < 0.1).astype(int).tolist(), "resolution": RESOLUTION})
    wrong = json.dumps({"occupancy": np.zeros((WRONG_CELLS, WRONG_CELLS), int).tolist(), "resolution": RESOLUTION})
    statuses: Counter[int] = Counter()
    deadline = time.monotonic() + seconds

    async def client(index: int, http: httpx.AsyncClient) -> None:
        k = index
        while time.monotonic() < deadline:
            body = wrong if k % 2 else valid
            k += 1
            try:
                response = await http.post("/v1/weights", content=body, headers={"content-type": "application/json"})
                statuses[response.status_code] += 1
            except httpx.TransportError:
                statuses[0] += 1

    limits = httpx.Limits(max_connections=clients)
    async with httpx.AsyncClient(base_url=url, timeout=60.0, limits=limits) as http:
        await asyncio.gather(*(client(i, http) for i in range(clients)))
    return statuses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--seconds", type=float, default=20.0, help="duration of the load (<= 40)")
    args = parser.parse_args()
    if not 0 < args.seconds <= 40:
        parser.error(f"--seconds must be in (0, 40], got {args.seconds}")
    import httpx

    from tests.orncbf.untrained_checkpoints import write_untrained_checkpoint

    with tempfile.TemporaryDirectory() as scratch:
        checkpoint = write_untrained_checkpoint(Path(scratch) / "dubins-100")
        port = 18000 + os.getpid() % 1000
        env = {**os.environ, "ORNCBF_TORCH_THREADS": "1", "ORNCBF_INFERENCE_THREADS": "2"}
        command = [sys.executable, "-m", "orncbf_cli", "serve", "--checkpoint", str(checkpoint)]
        server = subprocess.Popen(
            [*command, "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning"], cwd=REPOSITORY, env=env
        )
        url = f"http://127.0.0.1:{port}"
        try:
            deadline = time.monotonic() + 180
            while time.monotonic() < deadline:
                try:
                    if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                        break
                except httpx.TransportError:
                    time.sleep(0.2)
            warm, warm_peak = rss_mib(server.pid, "VmRSS"), rss_mib(server.pid, "VmHWM")
            statuses = asyncio.run(load(url, args.clients, args.seconds))
            peak = rss_mib(server.pid, "VmHWM")
        finally:
            server.terminate()
            server.wait(timeout=20)
    print(
        json.dumps(
            {
                "clients": args.clients,
                "seconds": args.seconds,
                "rss_after_warm_up_mib": round(warm, 1),
                "peak_rss_before_load_mib": round(warm_peak, 1),
                "peak_rss_mib": round(peak, 1),
                "statuses": dict(sorted(statuses.items())),
                "load_average": os.getloadavg(),
                "cpus": os.cpu_count(),
            }
        )
    )


if __name__ == "__main__":
    main()
