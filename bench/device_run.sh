#!/usr/bin/env bash
# The prepared accelerator run of issue 15 (bench/device_run.py): on a machine with one NVIDIA
# GPU, JAX and torch with CUDA, it finishes within 8 minutes; --cpu is the quick check the test
# suite runs.
#   bash bench/device_run.sh [--wheel PATH]... [--cpu] [--sections ...] [--json OUT]
# --wheel installs a wheel from a path first, without its dependencies and without an index
# (hj_reachability carried to a machine that reaches no package index).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
python=${PYTHON:-python}
wheels=()
args=()
while [ $# -gt 0 ]; do
  case $1 in
    --wheel)
      [ $# -ge 2 ] || { echo "--wheel needs a path to a .whl file" >&2; exit 2; }
      wheels+=("$2"); shift 2 ;;
    *) args+=("$1"); shift ;;
  esac
done
for wheel in "${wheels[@]}"; do
  [ -f "$wheel" ] || { echo "--wheel $wheel: no such file (give the path of a .whl)" >&2; exit 2; }
  "$python" -m pip install --quiet --no-deps --no-index "$wheel"
done
# JAX would otherwise take 75% of the GPU at start; the sections measure their own peaks.
export XLA_PYTHON_CLIENT_PREALLOCATE=false
export PYTHONPATH="$root${PYTHONPATH:+:$PYTHONPATH}"
cd "$root"
exec timeout 480 "$python" bench/device_run.py "${args[@]}"
