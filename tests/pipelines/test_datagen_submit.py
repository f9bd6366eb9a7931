"""`orncbf datagen submit` against a Jobs API that is still starting, or that refuses the job.

A real head whose job agent registers late cannot be produced on demand (it is a race that a
loaded machine sometimes loses), so a named fake stands in for that one answer: `FakeJobsAPI`, a
local HTTP server speaking the two routes the Ray client calls (`GET /api/version`,
`POST /api/jobs/`). The real head is tests/pipelines/test_datagen_cluster.py's.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
import ray

from orncbf_cli.main import main
from pipelines.datagen.submit import NO_AGENT, SubmitError, submit_job
from pipelines.datagen.validation import parse_spec
from schemas.spec_file import read_spec_file as read_spec

TINY = Path(__file__).resolve().parents[2] / "specs" / "dubins_tiny.yaml"


class FakeJobsAPI(ThreadingHTTPServer):
    """Answers `refusals` job submissions with `refusal` (HTTP 500), then accepts the next one."""

    def __init__(self, refusals: int, refusal: str) -> None:
        self.refusals, self.refusal, self.submissions = refusals, refusal, []
        super().__init__(("127.0.0.1", 0), Handler)

    @property
    def address(self) -> str:
        return f"http://127.0.0.1:{self.server_address[1]}"


class Handler(BaseHTTPRequestHandler):
    server: FakeJobsAPI

    def log_message(self, *args: object) -> None:  # quiet
        pass

    def answer(self, status: int, body: str, media: str = "application/json") -> None:
        data = body.encode()
        self.send_response(status)
        self.send_header("Content-Type", media)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def do_GET(self) -> None:
        self.answer(200, json.dumps({"version": "4", "ray_version": ray.__version__, "ray_commit": "fake"}))

    def do_POST(self) -> None:
        request = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.server.submissions.append(request)
        if len(self.server.submissions) <= self.server.refusals:
            self.answer(500, self.server.refusal, "text/plain")
        else:
            self.answer(200, json.dumps({"job_id": "raysubmit_fake", "submission_id": "raysubmit_fake"}))


@pytest.fixture
def jobs_api(request) -> Iterator[FakeJobsAPI]:
    server = FakeJobsAPI(*request.param)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()


@pytest.mark.parametrize("jobs_api", [(2, f"{NO_AGENT}, please try again later.")], indirect=True)
def test_a_head_whose_job_agent_is_still_starting_is_waited_for(jobs_api) -> None:
    spec = parse_spec(read_spec(TINY))
    assert submit_job(spec, "/tmp/store", jobs_api.address, agent_wait_s=30) == "raysubmit_fake"
    assert len(jobs_api.submissions) == 3
    assert all(s["entrypoint"] == jobs_api.submissions[0]["entrypoint"] for s in jobs_api.submissions)


@pytest.mark.parametrize("jobs_api", [(100, f"{NO_AGENT}, please try again later.")], indirect=True)
def test_an_agent_that_never_comes_is_an_error_naming_the_address_after_the_wait(jobs_api) -> None:
    spec = parse_spec(read_spec(TINY))
    with pytest.raises(SubmitError, match="the Ray Jobs API refused the job .*No available agent"):
        submit_job(spec, "/tmp/store", jobs_api.address, agent_wait_s=1.5)
    assert 2 <= len(jobs_api.submissions) <= 4  # one a second, then it gives up


@pytest.mark.parametrize("jobs_api", [(1, "entrypoint refused by policy")], indirect=True)
def test_any_other_refusal_is_a_one_line_error_at_once_with_exit_code_2(jobs_api, capsys) -> None:
    argv = ["datagen", "submit", str(TINY), "--store", "/tmp/store", "--address", jobs_api.address]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"--address '{jobs_api.address}': the Ray Jobs API refused the job" in err and "by policy" in err
    assert "Traceback" not in err and len(jobs_api.submissions) == 1
