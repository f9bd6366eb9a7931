"""The pipeline on a real local Ray cluster: byte-identical stores for any worker count, resume after
SIGKILL of a worker or of the driver, refusal of another spec, status JSON, shard failures."""

import json
import signal
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import ray
import zarr

from orncbf.costmaps import sample_costmap
from orncbf.grid import central_patch
from orncbf.reachability import solver_for
from orncbf.sdf import signed_distance
from orncbf.store import DatasetReader
from orncbf_cli.main import main
from pipelines.datagen.job import run_job
from pipelines.datagen.plan import JobPlan
from tests.pipelines.datagen_stores import (
    TINY,
    assert_done_shards_are_complete,
    assert_same_store,
    files_job,
    start_driver,
    tiny_spec,
    wait_for_shards,
)

# ray.init forks to start the cluster after other tests used JAX in this process; the child
# execs Ray's binaries at once, so the deadlock JAX warns about cannot happen.
pytestmark = pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning")


@pytest.fixture(scope="module")
def cluster() -> str:
    """A local Ray cluster of 2 CPUs for this module; yields its GCS address for other drivers."""
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, object_store_memory=256 * 1024**2, log_to_driver=False
    )
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The tiny Dubins job by the single-process library loop (no Ray)."""
    store = tmp_path_factory.mktemp("reference") / "store"
    assert run_job(tiny_spec(), str(store), in_process=True, progress=False).complete
    return store


def test_two_workers_write_the_library_loops_store(cluster, reference, tmp_path) -> None:
    store = tmp_path / "store"
    report = run_job(tiny_spec(), str(store), workers=2, progress=False)
    assert report.complete and report.samples_written == 64 and not report.failures
    assert_same_store(store, reference)

    reader = DatasetReader(store)
    plan = JobPlan.from_spec(tiny_spec())
    assert len(reader) == 64 and reader.spec == plan.spec_data
    root = zarr.open_group(store, mode="r")
    assert root["value"].shape == (64, 8, 8, 18) and root["sdf"].shape == (64, 20, 20)
    np.testing.assert_allclose(root["theta"][:], plan.grid.coordinates[2])
    assert root.attrs["finished"] is not None
    assert root["converged"][:].mean() > 0.5  # most tiny costmaps converge (unconverged ones are kept, flagged)

    spec = plan.spec  # costmap 5 solved directly, in this process, against what the workers stored
    occupancy = sample_costmap(spec.costmaps, 5, spec.seed).occupancy
    solver = solver_for(plan.dynamics, plan.grid.shape, spec.costmaps.resolution, plan.settings)
    direct = solver.solve(signed_distance(occupancy, spec.costmaps.resolution))
    sample = reader.sample(5 * 8)
    assert sample.source_index == 5 and sample.transform == 0
    np.testing.assert_array_equal(sample.value, central_patch(direct.value, spec.grid.patch))


def test_a_double_integrator_job_with_constant_edges_converges_on_two_workers(cluster, tmp_path) -> None:
    """`solver.position_boundary` reaches the workers' solves: each stored patch is this process's
    solve with the spec's boundary, not with hj's extrapolation, and every solve converged."""
    spec = tiny_spec("double_integrator_tiny", **{"solver.position_boundary": "constant"})
    store = tmp_path / "store"
    report = run_job(spec, str(store), workers=2, progress=False)
    assert report.complete and report.samples_written == 32 and not report.failures
    reader = DatasetReader(store)
    assert reader.spec["solver"]["position_boundary"] == "constant"
    root = zarr.open_group(store, mode="r")
    assert root["converged"][:].all() and np.all(root["final_time"][:] < spec.solver.max_time)

    plan = JobPlan.from_spec(spec)
    assert plan.settings.position_boundary == "constant"
    default = JobPlan.from_spec(tiny_spec("double_integrator_tiny")).settings
    resolution = spec.costmaps.resolution
    solvers = [solver_for(plan.dynamics, plan.grid.shape, resolution, s) for s in (plan.settings, default)]
    distance_to_hj_edges = []
    for index in range(spec.costmaps.count):
        sdf = signed_distance(sample_costmap(spec.costmaps, index, spec.seed).occupancy, resolution)
        stored = reader.sample(index * 8).value
        constant, hj_edges = (central_patch(s.solve(sdf).value, spec.grid.patch) for s in solvers)
        np.testing.assert_array_equal(stored, constant)
        distance_to_hj_edges.append(float(np.max(np.abs(stored - hj_edges))))
    assert max(distance_to_hj_edges) > 1e-3, distance_to_hj_edges  # the edges reach this small patch


def test_one_worker_writes_the_same_bytes(cluster, reference, tmp_path) -> None:
    store = tmp_path / "store"
    assert run_job(tiny_spec(), str(store), workers=1, progress=False).complete
    assert_same_store(store, reference)


def test_a_fresh_worker_imports_no_jax_before_the_thread_limit(cluster) -> None:
    @ray.remote
    def jax_after_importing_the_task_module() -> tuple[bool, bool]:
        import sys

        import pipelines.datagen.ray_runner as runner  # what a worker imports to run generate_shard

        before = "jax" in sys.modules
        return before, runner.limit_jax_threads(1)

    fresh = {"env_vars": {"ORNCBF_TEST_FRESH_WORKER": "1"}}  # a runtime env no other task used: a new process
    assert ray.get(jax_after_importing_the_task_module.options(runtime_env=fresh).remote()) == (False, True)


def test_a_killed_worker_is_retried(cluster, reference, tmp_path) -> None:
    store = tmp_path / "store"
    finished = {}
    runner = threading.Thread(
        target=lambda: finished.update(report=run_job(tiny_spec(), str(store), workers=1, progress=False))
    )
    runner.start()
    killed = kill_a_busy_worker(deadline=time.monotonic() + 60)
    runner.join(timeout=120)
    assert killed is not None, "no worker was seen running a shard"
    report = finished["report"]
    assert report.complete and not report.failures
    assert_same_store(store, reference)


def test_a_worker_that_dies_on_every_attempt_fails_its_shard(cluster, tmp_path) -> None:
    spec = tiny_spec(**{"workers.max_retries": 0, "costmaps.count": 2})  # one shard, no retry
    finished = {}
    runner = threading.Thread(
        target=lambda: finished.update(report=run_job(spec, str(tmp_path / "store"), workers=1, progress=False))
    )
    runner.start()
    killed = kill_a_busy_worker(deadline=time.monotonic() + 60)
    runner.join(timeout=120)
    assert killed is not None
    report = finished["report"]
    assert not report.complete and list(report.failures) == [0]
    [failure] = report.status["failures"]
    assert failure["shard"] == 0 and "after 1 attempts" in failure["error"]


def kill_a_busy_worker(deadline: float) -> int | None:
    """SIGKILL the first worker process (a descendant of this test) seen running a shard task."""
    while time.monotonic() < deadline:
        for process in psutil.Process().children(recursive=True):
            try:
                if process.cmdline()[:1] == ["ray::generate_shard"]:
                    process.send_signal(signal.SIGKILL)
                    return process.pid
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                continue
        time.sleep(0.05)
    return None


def test_a_killed_driver_leaves_only_complete_shards_and_resumes(cluster, reference, tmp_path) -> None:
    store = tmp_path / "store"
    driver = start_driver(TINY, store, "--address", cluster, "--workers", "1")
    try:
        done = wait_for_shards(store, at_least=1, deadline=time.monotonic() + 120, process=driver)
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
    finally:
        if driver.poll() is None:
            driver.kill()
    assert 1 <= done < 4, "the driver was not killed mid-run"
    time.sleep(1.0)  # the job's workers are being torn down; whatever they leave must be consistent
    assert_done_shards_are_complete(store, reference)

    report = run_job(tiny_spec(), str(store), workers=2, progress=False)  # resume
    assert report.complete and 0 < report.samples_written < 64
    assert_same_store(store, reference)


def test_another_spec_is_refused_with_the_difference(cluster, reference, capsys) -> None:
    other = tiny_spec(seed=1)
    other_file = reference.parent / "other.json"
    other_file.write_text(json.dumps(other.model_dump(mode="json")))
    assert main(["datagen", "run", str(other_file), "--store", str(reference), "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert "different spec" in error and "seed: stored 0, given 1" in error


def test_status_prints_progress_as_json(cluster, reference, capsys) -> None:
    assert main(["datagen", "status", "--store", str(reference)]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status == {"shards_total": 4, "shards_done": 4, "samples_done": 64, "complete": True, "failures": []}


def test_a_crashing_costmap_fails_its_shard_and_the_run_exits_1(cluster, tmp_path, capsys) -> None:
    spec = files_job(tmp_path / "maps", bad_costmap=1)
    spec_file = tmp_path / "files.json"
    spec_file.write_text(spec.model_dump_json())
    store = tmp_path / "store"
    assert main(["datagen", "run", str(spec_file), "--store", str(store), "--no-progress"]) == 1
    assert "shard 1 failed" in capsys.readouterr().err
    assert main(["datagen", "status", "--store", str(store)]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["shards_done"] == 2 and not status["complete"]
    [failure] = status["failures"]
    assert failure["shard"] == 1 and "costmap 1" in failure["error"] and "robot's cells" in failure["error"]


def test_workers_write_an_s3_store(cluster, reference, capsys) -> None:
    """Object storage on loopback (moto's S3 server); the credentials travel in the storage options."""
    import boto3
    from moto.server import ThreadedMotoServer

    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    try:
        host, port = server.get_host_and_port()
        options = {"endpoint_url": f"http://{host}:{port}", "key": "testing", "secret": "testing"}
        credentials = {"aws_access_key_id": "testing", "aws_secret_access_key": "testing", "region_name": "us-east-1"}
        boto3.client("s3", endpoint_url=options["endpoint_url"], **credentials).create_bucket(Bucket="datasets")
        uri = "s3://datasets/runs/dubins_tiny.zarr"
        report = run_job(tiny_spec(), uri, options, workers=2, progress=False)
        assert report.complete
        stored = DatasetReader(uri, storage_options=options)
        expected = DatasetReader(reference)
        every = np.arange(len(expected))
        for name, values in expected.read(every, ("occupancy", "sdf", "value", "converged")).items():
            np.testing.assert_array_equal(stored.read(every, (name,))[name], values)
        assert main(["datagen", "status", "--store", uri, "--storage-options", json.dumps(options)]) == 0
        assert json.loads(capsys.readouterr().out)["complete"] is True
    finally:
        server.stop()
