# The same check as every other CI run of this project: `bash .ci/run` (lint, types, tests,
# then the smoke training run that writes artifacts/checkpoints/), on a fresh runner.
name: ci

on:
  push:
  pull_request:

permissions:
  contents: read

concurrency:
  group: ci-${{ github.ref }}
  cancel-in-progress: ${{ github.event_name == 'pull_request' }}

jobs:
  test:
    runs-on: ubuntu-latest
    timeout-minutes: 90
    env:
      # constraints.txt pins torch==2.13.0; on PyPI that is the Linux CUDA build (several GB).
      # PyTorch's CPU index has the same release as 2.13.0+cpu, which pip prefers when it sees both.
      PIP_EXTRA_INDEX_URL: https://download.pytorch.org/whl/cpu
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            orncbf-stack/pyproject.toml
            constraints.txt
      - name: .ci/run
        run: bash .ci/run
      - name: Upload the CI-built checkpoints
        if: ${{ !cancelled() && hashFiles('artifacts/checkpoints/**') != '' }}
        uses: actions/upload-artifact@v4
        with:
          name: checkpoints
          path: artifacts/checkpoints/
          if-no-files-found: warn
          retention-days: 30
