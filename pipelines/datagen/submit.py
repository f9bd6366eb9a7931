"""Submit a job to a running Ray cluster through the Ray Jobs API.

The entrypoint is `orncbf datagen run --spec-json ... --address auto` on the cluster,
so the cluster's image must have orncbf installed (the deployment issue builds it) and
the store must be reachable from every node (object storage, or a shared filesystem).
The checked spec travels inline in the entrypoint: nothing on the submitting machine
has to be uploaded. Follow a job with `ray job logs --follow --address ADDR ID`, or
`ray job status`; `orncbf datagen status --store URI` reads progress from the store.
"""

from __future__ import annotations

import json
import shlex
import time
from collections.abc import Mapping
from typing import Any

from orncbf.redaction import secret_keys
from orncbf.store.attributes import spec_hash
from schemas.datagen import UNHASHED_FIELDS, JobSpec

NO_AGENT = "No available agent to submit job"  # Ray's answer before the head's job agent is up


def entrypoint(
    spec: JobSpec, store_uri: str, storage_options: Mapping[str, Any] | None = None, workers: int | None = None
) -> str:
    """The shell command the cluster runs: the resumable `run`, joined to that cluster."""
    command = ["orncbf", "datagen", "run", "--spec-json", spec.model_dump_json(), "--store", store_uri]
    command += ["--address", "auto", "--no-progress"]
    if secrets := secret_keys(storage_options or {}):
        # `ray job list`, `ray job status` and the dashboard show the entrypoint to anyone who reaches the API.
        raise SubmitError(
            f"--storage-options {', '.join(map(repr, secrets))} would be shown in the Ray job's entrypoint; "
            "give the cluster's pods the credentials instead (AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY, the "
            "orncbf-s3 secret in k8s/) and submit only non-secret options such as endpoint_url"
        )
    if storage_options:
        command += ["--storage-options", json.dumps(dict(storage_options), sort_keys=True)]
    if workers is not None:
        command += ["--workers", str(workers)]
    return shlex.join(command)


def submit_job(
    spec: JobSpec,
    store_uri: str,
    address: str,
    storage_options: Mapping[str, Any] | None = None,
    workers: int | None = None,
    agent_wait_s: float = 60.0,
) -> str:
    """Submit; returns the job's submission id. A head whose job agent is still starting is waited
    for up to `agent_wait_s`; any other refusal is a `SubmitError` naming the address."""
    from ray.job_submission import JobSubmissionClient

    try:
        client = JobSubmissionClient(address)
    except ConnectionError as error:
        raise SubmitError(f"--address {address!r}: no Ray Jobs API answers there ({error})") from None
    command = entrypoint(spec, store_uri, storage_options, workers)
    metadata = {"orncbf_job": spec.name, "orncbf_spec_hash": spec_hash(spec.model_dump(mode="json"), UNHASHED_FIELDS)}
    deadline = time.monotonic() + agent_wait_s
    while True:
        try:
            return client.submit_job(entrypoint=command, metadata=metadata)
        except RuntimeError as error:  # the client's form of an HTTP error from the Jobs API
            # A head that has just started answers before its job agent has registered (longer on a
            # loaded machine); that one error passes within seconds, so wait for it, not for others.
            if NO_AGENT not in str(error) or time.monotonic() >= deadline:
                raise SubmitError(f"--address {address!r}: the Ray Jobs API refused the job ({error})") from None
            time.sleep(1.0)


class SubmitError(ValueError):
    """A cluster address that does not answer as a Ray Jobs API."""
