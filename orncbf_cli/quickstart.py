"""`orncbf quickstart`: the main job end to end on the embedded default.

1. datagen  — a small ground-robot dataset on a local Ray cluster into a local Zarr store
2. train    — a small ORN-CBF from that store; checkpoints `best/` and `last/`
3. plot     — the learned h against the HJ target, and the training curves
4. serve    — the model server on 127.0.0.1; upload an occupancy grid, get the main network
              back, evaluate h and ∇h with the numpy runtime and filter one control
5. evaluate — a handful of closed-loop scenarios: ORN-CBF vs SDF-CBF vs no filter

Every step is one of the `orncbf` commands a user would run, started as a subprocess, so
this module imports neither Ray nor FastAPI. Re-running reuses what is done: the store
resumes (complete shards are skipped), training resumes from `last/` or is skipped when
finished, evaluation is skipped when its results exist.

The default specs ship inside this package (`orncbf_cli/quickstart_specs/`, found with
importlib.resources), so an installed orncbf runs the quickstart outside a checkout.
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from importlib import resources
from pathlib import Path

import numpy as np

PACKAGED_SPECS = resources.files("orncbf_cli") / "quickstart_specs"
SPEC_FILES = ("datagen.yaml", "train.yaml", "evaluate.yaml")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/quickstart"), help="where everything is written")
    parser.add_argument(
        "--specs",
        type=Path,
        help="folder with datagen.yaml, train.yaml, evaluate.yaml (default: the packaged orncbf_cli/quickstart_specs)",
    )
    parser.add_argument("--workers", type=int, default=2, help="local Ray workers for datagen and evaluation")


@contextlib.contextmanager
def specs_folder(chosen: Path | None) -> Iterator[Path]:
    """`chosen`, or the packaged specs as a folder on disk for as long as the quickstart runs
    (the steps are subprocesses that take file paths)."""
    if chosen is not None:
        yield chosen
        return
    with resources.as_file(PACKAGED_SPECS) as folder:
        yield folder


def run(args: argparse.Namespace) -> int:
    with specs_folder(args.specs) as specs:
        return run_from(specs, args)


def run_from(specs: Path, args: argparse.Namespace) -> int:
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    for name in SPEC_FILES:
        if not (specs / name).is_file():
            raise ValueError(f"--specs {specs} has no {name}")
    store, train_dir, plots, evaluation = out / "store", out / "train", out / "plots", out / "evaluation"
    started = time.perf_counter()

    step(1, "datagen: sampling warehouse costmaps and solving HJ reachability on a local Ray cluster")
    orncbf("datagen", "run", specs / "datagen.yaml", "--store", store, "--workers", args.workers, out=out)

    step(2, "train: a small ORN-CBF hypernetwork on the store")
    if training_finished(train_dir, specs / "train.yaml"):
        print(f"      reusing the finished run in {train_dir}", flush=True)
    else:
        resume = ["--resume"] if (train_dir / "last").is_dir() else []
        orncbf("train", specs / "train.yaml", "--store", store, "--out", train_dir, *resume, out=out)
    checkpoint = train_dir / "best"

    step(3, "plot: learned h against the HJ target")
    plots.mkdir(exist_ok=True)
    orncbf("plot", checkpoint, "--store", store, "--sample", 0, "--out", plots / "h_vs_value.png")

    step(4, "serve: model server on 127.0.0.1, upload an occupancy grid, run the runtime filter")
    served = serve_and_query(checkpoint, store)

    step(5, "evaluate: closed-loop scenarios (ORN-CBF, SDF-CBF, no filter)")
    if (evaluation / "results.json").is_file():
        print(f"      reusing {evaluation / 'results.json'}", flush=True)
    else:
        orncbf(
            "evaluate", specs / "evaluate.yaml", "--checkpoint", checkpoint, "--out", evaluation,
            "--workers", args.workers,
        )  # fmt: skip

    minutes = (time.perf_counter() - started) / 60
    print(f"\nquickstart done in {minutes:.1f} min", flush=True)
    print(f"  dataset store     {store}")
    print(f"  checkpoint        {checkpoint}  (and {train_dir / 'last'}, log {train_dir / 'train_log.jsonl'})")
    print(f"  plots             {plots}/")
    print(f"  model server      {served}; serve it again with `orncbf serve --checkpoint {checkpoint}`")
    print(f"  evaluation        {evaluation}/results.json, {evaluation}/")
    return 0


def step(number: int, text: str) -> None:
    print(f"\n[{number}/5] {text}", flush=True)


def orncbf(*arguments: object, out: Path | None = None) -> None:
    """Run one `orncbf` command with its own progress output; stop the quickstart if it fails."""
    command = [sys.executable, "-m", "orncbf_cli", *map(str, arguments)]
    done = subprocess.run(command, check=False)
    if done.returncode != 0:
        # The usual cause of a failure on a rerun: `out` was written from other specs (an
        # older quickstart), which the store and the resume check refuse to mix.
        hint = f"; if {out} was made from other specs, remove it or pass --out NEW_DIR" if out else ""
        raise SystemExit(
            f"orncbf quickstart: `orncbf {' '.join(map(str, arguments))}` exited {done.returncode} "
            f"(its message is above){hint}"
        )


def training_finished(train_dir: Path, spec_path: Path) -> bool:
    """True when `last/` was trained from this spec (up to what a resume may change) and
    reached its last epoch, and `best/` exists. A run from other specs is not reused: the
    resume that follows refuses it with the differing fields."""
    from orncbf.checkpoints.format import CheckpointError
    from orncbf.checkpoints.read import read_manifest
    from orncbf.training.run import unresumable_changes
    from schemas.spec_file import read_spec_file
    from schemas.train import TrainSpecError, parse_train_spec

    if not (train_dir / "best").is_dir():
        return False
    try:
        _, manifest, _ = read_manifest(train_dir / "last")
    except (CheckpointError, FileNotFoundError):
        return False
    spec = parse_train_spec(read_spec_file(spec_path, TrainSpecError), source=str(spec_path))
    same = not unresumable_changes(manifest.train_spec or {}, spec)
    return same and manifest.epoch is not None and manifest.epoch >= spec.epochs - 1


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def serve_and_query(checkpoint: Path, store: Path) -> str:
    """Start `orncbf serve`, send one stored occupancy grid, check the runtime against /v1/evaluate."""
    from orncbf.client import ModelClient
    from orncbf.runtime import SafetyFilter
    from orncbf.store import DatasetReader

    reader = DatasetReader(str(store))
    occupancy = np.asarray(reader.read([0], ["occupancy"])["occupancy"][0], dtype=bool)
    port = free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "orncbf_cli", "serve", "--checkpoint", str(checkpoint), "--port", str(port)],
    )
    url = f"http://127.0.0.1:{port}"
    try:
        with ModelClient(url) as client:
            deadline = time.monotonic() + 120
            while not _ready(client):
                if server.poll() is not None or time.monotonic() > deadline:
                    raise SystemExit("orncbf quickstart: the model server did not become ready")
                time.sleep(0.5)
            info = client.model_info()
            resolution = float(info["observation"]["resolution"])
            network = client.weights(occupancy, resolution=resolution)
            states = np.array([[0.0, 0.0, 0.0], [0.3, -0.2, 1.5], [-0.5, 0.4, -2.5]])
            h_local, grad_local = network.value_and_gradient(states)
            h_server, grad_server = client.evaluate(occupancy, states, resolution=resolution)
            agreement = float(max(np.abs(h_local - h_server).max(), np.abs(grad_local - grad_server).max()))
            from orncbf.dynamics import make_dynamics

            dynamics = make_dynamics(info["dynamics"]["name"], info["dynamics"].get("parameters"))
            safety = SafetyFilter(dynamics, network, alpha=2.6)
            u, filtered = safety(states[0], np.array([0.5]))
            print(
                f"      {url}: main network for a {occupancy.shape[0]}×{occupancy.shape[1]} grid; "
                f"h at the robot = {float(h_local[0]):+.3f} m; runtime vs /v1/evaluate max difference "
                f"{agreement:.1e}; filter: u_ref = 0.50 → u = {float(u[0]):+.2f} rad/s"
                f"{' (intervened)' if filtered['intervened'] else ''}",
                flush=True,
            )
            return "answered /v1/model, /v1/weights and /v1/evaluate (now stopped)"
    finally:
        server.terminate()
        server.wait(timeout=30)


def _ready(client: object) -> bool:
    try:
        return bool(client.ready())  # type: ignore[attr-defined]
    except Exception:  # the server is still starting: connection refused
        return False
