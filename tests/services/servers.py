"""Real servers for the service tests: `orncbf serve` in a subprocess on 127.0.0.1, and small checkpoints."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from orncbf.model import HyperNetworkConfig
from tests.orncbf.untrained_checkpoints import untrained_geometry, write_untrained_checkpoint

REPOSITORY = Path(__file__).resolve().parents[2]
# Small enough for quick tests, the same code path as the paper's 100×100 grids.
SHAPE, RESOLUTION = (24, 20), 0.25
SMALL_HYPER = HyperNetworkConfig(channels=(4, 8), pooled_size=2, latent_dim=16)


def small_checkpoint(directory: Path, variant: str = "orn", dynamics: str = "dubins_car", seed: int = 0) -> Path:
    geometry = untrained_geometry(dynamics, costmap_shape=SHAPE, resolution=RESOLUTION, patch=(8, 8))
    return write_untrained_checkpoint(
        directory, variant=variant, geometry=geometry, hidden=(16, 16, 8), hyper=SMALL_HYPER, seed=seed
    )  # type: ignore[arg-type]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def orncbf_command(*args: object) -> list[str]:
    return [sys.executable, "-m", "orncbf_cli", *map(str, args)]


class ServerProcess:
    """`orncbf serve` on a free loopback port; `url` answers once `wait_ready()` returns.

    Starting is separate from waiting so that several servers start in parallel (most of
    a start is importing torch).
    """

    def __init__(self, checkpoint: str | Path, env: dict[str, str] | None = None, *args: str) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        environment = {**os.environ, "ORNCBF_TORCH_THREADS": "1", "ORNCBF_INFERENCE_THREADS": "1", **(env or {})}
        command = orncbf_command("serve", "--checkpoint", checkpoint, "--port", self.port, "--log-level", "warning")
        self.process = subprocess.Popen(
            [*command, *args],
            cwd=REPOSITORY,
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )

    def wait_ready(self, timeout: float = 120.0) -> ServerProcess:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"orncbf serve exited with {self.process.returncode}: {self.stop()}")
            try:
                if httpx.get(f"{self.url}/readyz", timeout=1.0).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"orncbf serve did not become ready within {timeout} s: {self.stop()}")

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> str:
        """Terminate the server; its stderr."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
        _, stderr = self.process.communicate()
        return stderr
