"""What `orncbf evaluate` writes into --out: results.json, results.md and figures/*.png."""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from orncbf.dynamics import make_dynamics
from orncbf.evaluation import FILTERS, build_scenario
from orncbf.evaluation.figures import plot_h, plot_outcomes, plot_success_rates, plot_trajectories
from orncbf.evaluation.horizon_sweep import plot_success_vs_horizon, sweep_markdown, sweep_points
from orncbf.evaluation.methods import run_labels
from orncbf.evaluation.report import markdown_table, paired_table, summaries
from pipelines.ray_cluster import available_cpus
from schemas.evaluation import EvaluationSpec


def machine() -> dict[str, Any]:
    """Where the numbers were measured (timings depend on it)."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            names = [line.split(":", 1)[1].strip() for line in handle if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {"cpu": cpu, "cpus": available_cpus(), "python": platform.python_version(), "platform": platform.platform()}


def write_outputs(
    out: Path,
    spec: EvaluationSpec,
    filters: Sequence[str],
    sources: Mapping[str, Any],
    results: Sequence[Mapping[str, Any]],
    wall_seconds: float,
    workers: int,
) -> dict[str, Any]:
    """Write every output; returns the summary table {set: {filter: summary}}."""
    filters = run_labels(filters, spec.mpc.horizons)  # the run labels: an MPC method once per horizon
    out.mkdir(parents=True, exist_ok=True)
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    ordered = sorted(results, key=lambda r: (r["set"], r["index"], list(filters).index(r["filter"])))
    table = summaries(ordered, [s.name for s in spec.sets], filters)
    host = {**machine(), "workers": workers}
    document = {
        "spec": spec.model_dump(mode="json"),
        "filters": list(filters),
        "sources": dict(sources),
        "machine": host,
        "wall_seconds": wall_seconds,
        "summary": table,
        "runs": [{k: r[k] for k in ("set", "index", "filter", "record")} for r in ordered],
        "series": [{k: r[k] for k in ("set", "index", "filter", "series")} for r in ordered if "series" in r],
    }
    temporary = out / "results.json.partial"
    temporary.write_text(json.dumps(document, indent=1, allow_nan=False) + "\n")
    os.replace(temporary, out / "results.json")

    header = f"# {spec.name}\n\n{len(ordered)} runs in {wall_seconds:.0f} s on {workers} worker(s), "
    header += f"{host['cpu']} ({host['cpus']} CPUs).\n\n"
    set_names = [s.name for s in spec.sets]
    paired = "\nPaired collision-free runs:\n\n" + paired_table(ordered, set_names, filters, "collision_free")
    paired += "\nPaired successes:\n\n" + paired_table(ordered, set_names, filters)
    (out / "results.md").write_text(header + markdown_table(table) + paired)

    plot_success_rates(figures / "success_rates.png", table, filters, title=f"{spec.name}: success rate (95% CI)")
    if sweep_points(filters):  # methods with an MPC planner: the horizon sweep
        sweep = f"# {spec.name}: MPC horizon sweep\n\n" + sweep_markdown(ordered, table, filters)
        (out / "horizon_sweep.md").write_text(sweep)
        title = f"{spec.name}: collision and success rate against horizon (95% CI)"
        plot_success_vs_horizon(figures / "success_vs_horizon.png", table, filters, title=title)
    plot_outcomes(figures / "outcomes.png", table, filters, title=f"{spec.name}: outcomes")
    dynamics = make_dynamics(spec.dynamics.name, dict(spec.dynamics.parameters))
    by_scenario: dict[tuple[str, int], dict[str, Any]] = {}
    for r in ordered:
        if "series" in r:
            by_scenario.setdefault((r["set"], r["index"]), {})[r["filter"]] = r
    sets = {s.name: s for s in spec.sets}
    # the observation drawn beside the paths: what a learned filter (else the oracle) saw
    seers = [name for name, kind in FILTERS.items() if kind.learned or kind.solves_hj]
    learned_first = next((f for f in seers if f in filters), None)
    for (set_name, index), runs in sorted(by_scenario.items()):
        scenario = build_scenario(spec, sets[set_name], index, dynamics)
        plot_trajectories(figures / f"trajectories_{set_name}_{index}.png", scenario, runs, learned_first)
        plot_h(figures / f"h_{set_name}_{index}.png", runs, title=f"h along the trajectory, {set_name}/{index}")
    return table
