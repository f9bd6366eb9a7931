"""The MPC horizon sweep (paper sec. V-B, its success-rate figure): per horizon, every method
with a planner on the same scenarios; outcome rates with 95 % Wilson intervals (collision first:
the safety metric), the planner's fallbacks and solve times, McNemar tests between the methods at
each horizon on collision-free runs and on successes, and the figure of collision and success
rate against horizon, one line per method.

Run labels are `method@N<horizon>` (`orncbf.evaluation.methods`); methods without a planner
(a filter over the obstacle-blind nominal controller) have no horizon and are left out here.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orncbf.evaluation.figures import _pyplot
from orncbf.evaluation.methods import parse_label
from orncbf.evaluation.report import paired_successes

# collision first: the safety metric
OUTCOMES = ("collision", "success", "stalled", "timeout")
# the paired tests: the safety metric, then success
PAIRED = (("collision_free", "Paired collision-free runs"), ("success", "Paired successes"))


def sweep_points(labels: Sequence[str]) -> dict[str, dict[int, str]]:
    """{method: {horizon: label}} over the labels that carry a horizon, in their order."""
    points: dict[str, dict[int, str]] = {}
    for label in labels:
        method, horizon = parse_label(label)
        if horizon is not None:
            points.setdefault(method, {})[horizon] = label
    return points


def planner_numbers(records: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Fallback share and solve times over the runs of one label (solve-weighted)."""
    stats = [r["mpc"] for r in records if "mpc" in r]
    solves = np.array([s["solves"] for s in stats], dtype=np.float64)
    if not len(stats) or solves.sum() == 0:
        return {"solves": 0, "fallback_rate": 0.0, "timeout_rate": 0.0, "solve_ms_mean": 0.0, "solve_ms_p99_max": 0.0}
    return {
        "solves": int(solves.sum()),
        "fallback_rate": float(sum(s["fallbacks"] for s in stats) / solves.sum()),
        "timeout_rate": float(sum(s["timeouts"] for s in stats) / solves.sum()),
        "solve_ms_mean": float(np.sum([s["solve_ms_mean"] * s["solves"] for s in stats]) / solves.sum()),
        "solve_ms_p99_max": float(max(s["solve_ms_p99"] for s in stats)),
    }


def _rate(entry: Mapping[str, Any] | None) -> str:
    if entry is None or entry["rate"] is None:
        return "–"
    low, high = entry["ci95"]
    return f"{100 * entry['rate']:.0f}% [{100 * low:.0f}, {100 * high:.0f}]"


def sweep_markdown(
    results: Sequence[Mapping[str, Any]], table: Mapping[str, Mapping[str, Mapping[str, Any]]], labels: Sequence[str]
) -> str:
    """Per set and horizon: each method's outcomes and planner numbers, then the paired tests."""
    points = sweep_points(labels)
    horizons = sorted({h for per_method in points.values() for h in per_method})
    lines = [
        "| set | N | method | runs | collision [95% CI] | success | stalled | timeout | fallbacks | "
        "solve ms mean / p99 max |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    pair_header = ["| set | N | A | B | scenarios | only A | only B | McNemar p |", "|---|---|---|---|---|---|---|---|"]
    pairs: dict[str, list[str]] = {rate: list(pair_header) for rate, _ in PAIRED}
    for set_name, per_label in table.items():
        for horizon in horizons:
            present = [(m, per[horizon]) for m, per in points.items() if horizon in per]
            for method, label in present:
                s = per_label[label]
                if not s["runs"]:
                    continue
                records = [r["record"] for r in results if r["set"] == set_name and r["filter"] == label]
                mpc = planner_numbers(records)
                outcomes = " | ".join(_rate(s.get(key)) for key in OUTCOMES)
                lines.append(
                    f"| {set_name} | {horizon} | {method} | {s['runs']} | {outcomes} | "
                    f"{100 * mpc['fallback_rate']:.1f}% of {mpc['solves']} | "
                    f"{mpc['solve_ms_mean']:.1f} / {mpc['solve_ms_p99_max']:.1f} |"
                )
            for (first, a), (second, b) in itertools.combinations(present, 2):
                for rate, _ in PAIRED:
                    pair = paired_successes(results, set_name, a, b, rate)
                    if pair["scenarios"]:
                        pairs[rate].append(
                            f"| {set_name} | {horizon} | {first} | {second} | {pair['scenarios']} | "
                            f"{pair[f'only_{a}']} | {pair[f'only_{b}']} | {pair['p_value']:.3g} |"
                        )
    sections = [f"{title} at each horizon:\n\n" + "\n".join(pairs[rate]) for rate, title in PAIRED]
    return "\n\n".join(["\n".join(lines), *sections]) + "\n"


def plot_success_vs_horizon(
    path: str | Path, table: Mapping[str, Mapping[str, Mapping[str, Any]]], labels: Sequence[str], title: str = ""
) -> None:
    """Collision rate (the safety metric) and success rate (the paper's figure) against horizon, side by
    side, one line per (set, method), 95 % Wilson intervals as error bars."""
    plt = _pyplot()
    figure, axes = plt.subplots(1, 2, figsize=(10.4, 4.0), sharex=True)
    for axis, rate in zip(axes, ("collision", "success"), strict=True):
        for set_name, per_label in table.items():
            for method, per_horizon in sweep_points(labels).items():
                horizons = sorted(per_horizon)
                entries = [per_label[per_horizon[h]][rate] for h in horizons]
                rates = np.array([100 * (e["rate"] or 0.0) for e in entries])
                low = np.array([100 * e["ci95"][0] for e in entries])
                high = np.array([100 * e["ci95"][1] for e in entries])
                name = method if len(table) == 1 else f"{set_name}: {method}"
                axis.errorbar(
                    horizons, rates, yerr=[np.maximum(rates - low, 0), np.maximum(high - rates, 0)],
                    marker="o", capsize=3, label=name,
                )  # fmt: skip
        axis.set_xlabel("MPC prediction horizon N (steps)")
        axis.set_ylabel(f"{rate} rate (%)")
        axis.set_ylim(0, 105)
    axes[1].legend(fontsize=8)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
