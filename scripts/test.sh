#!/usr/bin/env bash
# Runs the lint, type checks and the default test suite in its own environment.
set -euo pipefail
. "$(dirname "$0")/env.sh" "$(cd "$(dirname "$0")/.." && pwd)/.venv-test" dev
ruff check orncbf orncbf_cli schemas pipelines services tests bench
mypy
set +e
python -m pytest "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing on purpose" >&2
  exit 1
fi
exit "$status"
