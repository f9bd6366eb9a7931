"""The pipeline against clusters it does not own: a `ray start` head (Ray Jobs submission, the whole
cluster SIGKILLed mid-run) and the embedded cluster of a driver that is SIGKILLed.

Every process killed here is a descendant of a process this test started, killed by pid.
"""

import contextlib
import io
import os
import secrets
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from orncbf_cli.main import main
from pipelines.datagen.job import run_job
from tests.pipelines.datagen_stores import (
    REPO,
    TINY,
    assert_done_shards_are_complete,
    assert_same_store,
    start_driver,
    tiny_spec,
    wait_for_shards,
)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class RayHead:
    """`ray start --head --block` with its own ports and temp dir; every Ray process is its descendant."""

    def __init__(self) -> None:
        self.port, self.dashboard_port = free_port(), free_port()
        self.temp_dir = f"/tmp/rt_{secrets.token_hex(4)}"  # short: Ray's socket paths have a length limit
        ports = {
            "--port": self.port,
            "--dashboard-port": self.dashboard_port,
            "--ray-client-server-port": free_port(),
            "--dashboard-agent-listen-port": free_port(),
            "--dashboard-agent-grpc-port": free_port(),
            "--runtime-env-agent-port": free_port(),
            "--metrics-export-port": free_port(),
        }
        command = ["ray", "start", "--head", "--block", "--num-cpus", "2", "--include-dashboard", "true"]
        command += ["--dashboard-host", "127.0.0.1", "--temp-dir", self.temp_dir, "--disable-usage-stats"]
        command += [str(part) for option in ports.items() for part in option]
        self.log = open(f"{self.temp_dir}.log", "wb")  # closed in kill()
        self.process = subprocess.Popen(command, stdout=self.log, stderr=subprocess.STDOUT)

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    @property
    def dashboard(self) -> str:
        return f"http://127.0.0.1:{self.dashboard_port}"

    def wait_until_up(self, deadline: float) -> None:
        from ray.job_submission import JobSubmissionClient

        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise AssertionError(Path(f"{self.temp_dir}.log").read_text()[-3000:])
            try:
                JobSubmissionClient(self.dashboard).list_jobs()
                return
            except Exception:
                time.sleep(0.5)
        raise AssertionError("the Ray head did not come up in time")

    def kill(self) -> None:
        """SIGKILL the head and every Ray process it started (the whole cluster dies at once)."""
        kill_tree(self.process.pid)
        self.process.wait(timeout=30)
        self.log.close()
        shutil.rmtree(self.temp_dir, ignore_errors=True)
        Path(f"{self.temp_dir}.log").unlink(missing_ok=True)


def kill_tree(pid: int) -> list[int]:
    """SIGKILL `pid` and its descendants, each by pid; returns the pids."""
    try:
        root = psutil.Process(pid)
        processes = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []
    for process in processes:
        try:
            process.send_signal(signal.SIGKILL)
        except psutil.NoSuchProcess:
            continue
    return [p.pid for p in processes]


@pytest.fixture(scope="module")
def head() -> RayHead:
    head = RayHead()
    try:
        head.wait_until_up(time.monotonic() + 120)
        yield head
    finally:
        if head.process.poll() is None:
            head.kill()


@pytest.fixture(scope="module")
def submitted(head: RayHead, tmp_path_factory) -> Path:
    """The tiny job submitted through the Ray Jobs API and run to the end on the head."""
    from ray.job_submission import JobStatus, JobSubmissionClient

    store = tmp_path_factory.mktemp("submitted") / "store"
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        assert main(["datagen", "submit", str(TINY), "--store", str(store), "--address", head.dashboard]) == 0
    job_ids = printed.getvalue().split()
    assert len(job_ids) == 1
    client = JobSubmissionClient(head.dashboard)
    deadline = time.monotonic() + 180
    while (status := client.get_job_status(job_ids[0])) not in {JobStatus.SUCCEEDED, JobStatus.FAILED}:
        assert time.monotonic() < deadline, "the submitted job did not finish in time"
        time.sleep(1.0)
    assert status == JobStatus.SUCCEEDED, client.get_job_logs(job_ids[0])[-3000:]
    return store


def test_submit_prints_the_job_id_and_the_job_completes_the_store(head, submitted) -> None:
    from ray.job_submission import JobSubmissionClient

    [job] = [j for j in JobSubmissionClient(head.dashboard).list_jobs() if j.type == "SUBMISSION"]
    assert job.submission_id.startswith("raysubmit_") and job.metadata["orncbf_job"] == "dubins_tiny"
    assert job.entrypoint.startswith("orncbf datagen run --spec-json")
    report = run_job(tiny_spec(), str(submitted), in_process=True, progress=False)  # nothing left to do
    assert report.complete and report.samples_written == 0


def test_the_whole_cluster_killed_mid_run_leaves_only_complete_shards(head, submitted, tmp_path) -> None:
    store = tmp_path / "store"
    driver = start_driver(TINY, store, "--address", head.address, "--workers", "1")
    try:
        done = wait_for_shards(store, at_least=1, deadline=time.monotonic() + 120, process=driver)
        head.kill()  # GCS, raylet, workers, dashboard: all at once
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
    finally:
        kill_tree(driver.pid)
    assert 1 <= done < 4, "the cluster was not killed mid-run"
    assert_done_shards_are_complete(store, submitted)
    report = run_job(tiny_spec(), str(store), in_process=True, progress=False)  # resume without any cluster
    assert report.complete and 0 < report.samples_written < 64
    assert_same_store(store, submitted)


@pytest.mark.slow  # the store side: the driver kill in test_datagen_ray; the fate-sharing: the light test below
def test_an_embedded_cluster_dies_with_its_killed_driver(submitted, tmp_path) -> None:
    store = tmp_path / "store"
    driver = start_driver(TINY, store, "--workers", "1")  # no --address: the driver starts its own cluster
    try:
        done = wait_for_shards(store, at_least=1, deadline=time.monotonic() + 180, process=driver)
        cluster = psutil.Process(driver.pid).children(recursive=True)
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
        _, alive = psutil.wait_procs(cluster, timeout=30)
    finally:
        kill_tree(driver.pid)
    alive = [p for p in alive if _running(p)]
    names = [p.name() for p in alive]
    for process in alive:  # Ray's agents poll for their raylet and exit within a minute; do not wait
        kill_tree(process.pid)
    assert cluster and set(names) <= LINGERING_AGENTS, f"Ray processes outlived their driver: {names}"
    assert 1 <= done < 4
    assert_done_shards_are_complete(store, submitted)
    assert run_job(tiny_spec(), str(store), in_process=True, progress=False).complete
    assert_same_store(store, submitted)


LINGERING_AGENTS = {"ray::DashboardAgent", "ray::RuntimeEnvAgent"}  # they never write to the store

# A driver that starts the pipelines' embedded cluster (as `orncbf datagen run` without --address
# does), keeps one worker busy, says "ready" and waits to be killed.
EMBEDDED_DRIVER = """
import time
import ray
from pipelines.ray_cluster import join_or_start

assert join_or_start(None, 1)
ray.get(ray.remote(lambda: None).remote())  # a worker process exists
busy = ray.remote(lambda: time.sleep(600)).remote()  # and keeps running
print("ready", flush=True)
time.sleep(600)
"""


def test_an_embedded_cluster_dies_with_its_killed_driver_light(tmp_path) -> None:
    """The fate-sharing of the slow test above, without a datagen job: seconds, not minutes."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    log = tmp_path / "driver.log"
    with open(log, "wb") as stderr:
        command = [sys.executable, "-c", EMBEDDED_DRIVER]
        driver = subprocess.Popen(command, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=stderr)
    try:
        up = select.select([driver.stdout], [], [], 180)[0]  # the cluster is up, or the driver died
        assert up, f"the embedded cluster did not come up in 180 s: {log.read_text()[-3000:]}"
        assert driver.stdout.readline() == b"ready\n", log.read_text()[-3000:]
        cluster = psutil.Process(driver.pid).children(recursive=True)
        started = {p.name() for p in cluster}
        driver.send_signal(signal.SIGKILL)
        driver.wait(timeout=30)
        _, alive = psutil.wait_procs(cluster, timeout=30)
    finally:
        kill_tree(driver.pid)
        driver.wait(timeout=30)
        driver.stdout.close()
    alive = [p for p in alive if _running(p)]
    names = [p.name() for p in alive]
    for process in alive:
        kill_tree(process.pid)
    assert {"gcs_server", "raylet"} <= started, started
    assert set(names) <= LINGERING_AGENTS, f"Ray processes outlived their driver: {names}"


def _running(process: psutil.Process) -> bool:
    try:
        return process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False
