"""Per-tick cost of each evaluation filter and of its CBF rebuild on a new observation.

    python bench/evaluation_filters.py --checkpoint-dir /work/eval_runs  # quad_orn/best, quad_on/best, ...

One observation of scenario 0 of each preset, then `--ticks` filter calls at states near
the robot; prints mean and 99th-percentile µs per call and ms per rebuild, one thread.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from orncbf.evaluation import Evaluation, LearnedSource, build_scenario
from orncbf.sim import sensor_heading
from schemas.evaluation import parse_evaluation_spec
from schemas.spec_file import read_spec_file

torch.set_num_threads(1)
PRESETS = {
    "quadcopter": ("specs/evaluate/quadcopter.yaml", "quad", ["orn", "on", "ecbf", "oracle", "none"]),
    "ground_robot": ("specs/evaluate/ground_robot.yaml", "ground1000", ["orn", "on", "sdf_cbf", "oracle", "none"]),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--checkpoint-dir", type=Path, required=True)
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--rebuilds", type=int, default=5)
    args = parser.parse_args()
    for preset, (path, prefix, filters) in PRESETS.items():
        spec = parse_evaluation_spec(read_spec_file(path))
        learned = {v: LearnedSource(str(args.checkpoint_dir / f"{prefix}_{v}" / "best")) for v in ("orn", "on")}
        evaluation = Evaluation(spec, learned, filters)
        scenario = build_scenario(spec, spec.sets[0], 0, evaluation.dynamics)
        rng = np.random.default_rng(0)
        state = scenario.start.copy()
        state[0] += 2.0  # into the trees / towards the first rack
        for name in filters:
            plugin = evaluation.plugins[name]
            observation = plugin.sensor.observe(
                scenario.world, state, sensor_heading(evaluation.dynamics, state, scenario.goal)
            )
            rebuild = []
            for _ in range(args.rebuilds):
                started = time.perf_counter()
                plugin.filter.observe(observation)
                rebuild.append(time.perf_counter() - started)
            ticks = []
            for _ in range(args.ticks):
                x = state.copy()
                x[:2] += rng.uniform(-0.3, 0.3, 2)
                if evaluation.dynamics.state_dim == 4:
                    x[2:] = rng.uniform(-1.5, 1.5, 2)
                u_ref = evaluation.nominal(x, scenario.goal)
                started = time.perf_counter()
                plugin.filter(x, u_ref)
                ticks.append(time.perf_counter() - started)
            ticks_us = 1e6 * np.array(ticks)
            print(
                f"{preset:13s} {name:8s} tick {ticks_us.mean():7.1f} µs (p99 {np.percentile(ticks_us, 99):7.1f})   "
                f"rebuild {1e3 * np.median(rebuild):8.2f} ms (median of {args.rebuilds})"
            )


if __name__ == "__main__":
    main()
