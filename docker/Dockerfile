# syntax=docker/dockerfile:1
# orncbf images, built from the repository root:
#
#   docker build -f docker/Dockerfile --target server -t orncbf-server:0.1.0 .
#   docker build -f docker/Dockerfile --target worker -t orncbf-worker:0.1.0 .
#
# (scripts/build-images.sh runs both, and takes another engine, base image or torch source.)
#
# server: orncbf[serve], runs `orncbf serve` (the model server) on port 8000.
# worker: orncbf[pipeline], a Ray node image for KubeRay (head, workers, job submitter):
#         `ray` and `orncbf` on PATH for every shell KubeRay starts, bash and wget present.
# The k8s/ manifests name them orncbf-<target> (tests/k8s check that).

# A patch-level tag, so a rebuild gets the same Python; pin the digest too
# (python:3.11.11-slim-bookworm@sha256:...) where builds must be bit-for-bit repeatable.
ARG PYTHON_IMAGE=python:3.11.11-slim-bookworm

# A directory of wheels that the torch install searches besides its index. Empty unless a
# build replaces it with a build context of that name (`--build-context torch-wheels=DIR`),
# for builds that cannot reach the PyTorch index. scratch is no image: nothing is pulled.
FROM scratch AS torch-wheels

FROM ${PYTHON_IMAGE} AS base
ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
# One fixed non-root identity (uid/gid 10001) that the manifests' securityContext names.
RUN groupadd --gid 10001 orncbf \
 && useradd --uid 10001 --gid 10001 --create-home --home-dir /home/orncbf --shell /bin/bash orncbf

FROM base AS builder
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
COPY constraints.txt ./
# torch alone and first, as scripts/env.sh does, so that constraints.txt decides the build.
# On PyPI, torch==2.13.0 for Linux is the CUDA build (several GB of CUDA wheels); the CPU
# build of the same release (2.13.0+cpu, which `==2.13.0` admits) lives on PyTorch's CPU
# index. Once installed, the constraint is met and the installs below leave it alone.
# TORCH_INDEX_URL: a mirror of that index; or, with the CPU wheel in torch-wheels, an index
# that has torch's dependencies (with PyPI, pip still takes the wheel: 2.13.0+cpu sorts
# above PyPI's CUDA 2.13.0).
ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
RUN --mount=type=bind,from=torch-wheels,target=/tmp/torch-wheels \
    pip install --index-url "${TORCH_INDEX_URL}" --find-links /tmp/torch-wheels -c constraints.txt torch
COPY pyproject.toml README.md ./
COPY orncbf-stack/pyproject.toml ./orncbf-stack/
COPY orncbf ./orncbf
COPY orncbf_cli ./orncbf_cli
COPY schemas ./schemas
COPY pipelines ./pipelines
COPY services ./services

# orncbf's extras need orncbf-stack (schemas, pipelines, services, the `orncbf` command),
# the second distribution of this repository: it is installed from its folder beside them.
FROM builder AS server-build
# s3fs (which brings aiohttp) lets ORNCBF_CHECKPOINT be an s3:// or http(s):// URI: fsspec
# needs them for those schemes and the serve extra does not list them.
RUN pip install -c constraints.txt ".[serve]" ./orncbf-stack "s3fs>=2024.6"

FROM builder AS worker-build
RUN pip install -c constraints.txt ".[pipeline]" ./orncbf-stack

FROM base AS server
COPY --from=server-build /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH \
    ORNCBF_HOST=0.0.0.0 \
    ORNCBF_PORT=8000 \
    ORNCBF_CHECKPOINT_CACHE=/var/cache/orncbf/checkpoints
# The cache directory exists and is the user's, for a plain `docker run`; on Kubernetes an
# emptyDir is mounted there (the root filesystem is read-only).
RUN mkdir -p /var/cache/orncbf/checkpoints && chown -R 10001:10001 /var/cache/orncbf
USER 10001:10001
WORKDIR /home/orncbf
EXPOSE 8000
# The checkpoint comes from ORNCBF_CHECKPOINT (or `--checkpoint URI` after the image name);
# `orncbf serve` loads and verifies it before it listens.
ENTRYPOINT ["orncbf"]
CMD ["serve"]

FROM base AS worker
# KubeRay's default head/worker probes run wget against the Ray dashboard agent.
RUN apt-get update \
 && apt-get install -y --no-install-recommends wget \
 && rm -rf /var/lib/apt/lists/*
COPY --from=worker-build /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
# KubeRay starts Ray with `bash -lc`; a login shell resets PATH from /etc/profile, which then
# sources /etc/profile.d, so the venv goes back on PATH there.
RUN printf 'export PATH=/opt/venv/bin:$PATH\n' > /etc/profile.d/orncbf-venv.sh
# The specs ship in the image too: `orncbf datagen run /opt/orncbf/specs/dubins_tiny.yaml ...`.
COPY specs /opt/orncbf/specs
USER 10001:10001
WORKDIR /home/orncbf
# No ENTRYPOINT: KubeRay sets the command of every Ray container (`ray start ...`), and
# `docker run orncbf-worker orncbf datagen run ...` runs any CLI command as it is.
CMD ["bash"]
