# Sourced by the entry scripts: create (or reuse) a virtual environment with the
# project installed, all installs pinned through constraints.txt.
#   usage: . scripts/env.sh VENV_DIR EXTRAS
set -euo pipefail
venv_dir=$1
extras=$2
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
stamp="$venv_dir/.orncbf-stamp"
stack="$root/orncbf-stack"  # the second distribution: schemas, pipelines, services, the CLI
want=$(cat "$root/pyproject.toml" "$stack/pyproject.toml" "$root/constraints.txt" | sha256sum | cut -d' ' -f1)-$extras
if [ ! -x "$venv_dir/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "== setting up $venv_dir (orncbf[$extras]) =="
  python3 -m venv "$venv_dir"
  "$venv_dir/bin/python" -m pip install --quiet --upgrade pip
  # torch first and alone, so the constraint decides which wheel (the local CPU build).
  "$venv_dir/bin/python" -m pip install --quiet -c "$root/constraints.txt" torch
  # both folders in one install: orncbf's extras need orncbf-stack, which is found here, not on an index
  "$venv_dir/bin/python" -m pip install --quiet -c "$root/constraints.txt" -e "$root[$extras]" -e "$stack"
  echo "$want" > "$stamp"
fi
export PATH="$venv_dir/bin:$PATH"
cd "$root"
