"""bench/device_run.sh: the accelerator run's quick CPU mode prints every figure beside the paper's."""

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "bench" / "device_run.sh"
# The figures printed beside the paper's RTX 3090 numbers (0.21 s per Dubins sample, 3.67 s per
# double-integrator sample, 18 s per 20,000-sample epoch).
PAPER_FIGURES = {
    "dubins_seconds_per_sample_single": 0.2106,
    "dubins_seconds_per_sample_batched": 0.2106,
    "double_integrator_seconds_per_sample": 3.667,
    "train_seconds_per_step": 0.0144,
    "train_seconds_per_epoch_20000": 18.0,
}


def run(*arguments: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHON": sys.executable, "OMP_NUM_THREADS": "1"}
    return subprocess.run(["bash", str(SCRIPT), *arguments], capture_output=True, text=True, timeout=400, env=env)


def test_cpu_mode_prints_each_figure_next_to_the_papers_and_exits_0(tmp_path):
    out = tmp_path / "figures.json"
    done = run("--cpu", "--json", str(out))
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for figure, paper in PAPER_FIGURES.items():
        line = re.search(rf"^{figure}\s+(\S+)\s+(\S+)\s+s/", done.stdout, re.MULTILINE)
        assert line, f"{figure} not printed:\n{done.stdout}"
        assert float(line.group(1)) > 0
        assert float(line.group(2)) == float(f"{paper:.4g}")
    figures = json.loads(out.read_text())
    assert not [key for key in figures if key.endswith("_error")]
    for figure in PAPER_FIGURES:
        assert math.isfinite(figures[figure]) and figures[figure] > 0
    # The sections ran their own processes on the tiny grids, with their memory peaks.
    assert figures["dubins_grid"] == [24, 24, 12] and figures["double_integrator_grid"] == [12, 12, 5, 5]
    for section in ("dubins", "double_integrator", "train"):
        assert figures[f"{section}_host_peak_mib"] > 50


def test_a_missing_wheel_is_refused_with_its_path():
    done = run("--wheel", "/nonexistent/hj_reachability-0.7.0-py3-none-any.whl", "--cpu")
    assert done.returncode == 2
    assert "--wheel /nonexistent/hj_reachability-0.7.0-py3-none-any.whl: no such file" in done.stderr
