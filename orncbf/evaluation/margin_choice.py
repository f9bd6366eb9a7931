"""The closed-loop margin δ chosen from a margin sweep (`orncbf margin-sweep`).

The calibrated δ bounds the false-safe rate at patch nodes, not the collision rate of the
closed loop (docs/evaluation.md): the margin a robot drives with is chosen on scenarios of a
development seed, never on the seeds it is reported on. The rule, per learned filter over all
of its sets together:

    fewest collisions  →  most successes  →  smallest δ

Collisions first (the safety metric); among equally safe margins the one that reaches the goal
most often (a larger δ stalls more: the safe set shrinks); then the smallest, the least
conservative. One row per (δ, set, filter) as sweep.json stores it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


def choose_margin(rows: Sequence[Mapping[str, Any]], filter_name: str) -> dict[str, Any]:
    """The chosen δ for `filter_name` and its pooled counts: {"margin", "runs", "collisions", "successes"}."""
    pooled: dict[float, list[int]] = {}
    for row in rows:
        if row["filter"] != filter_name or not row["runs"]:
            continue
        counts = pooled.setdefault(float(row["margin"]), [0, 0, 0])
        counts[0] += int(row["runs"])
        counts[1] += int(row["collision"]["count"])
        counts[2] += int(row["success"]["count"])
    if not pooled:
        raise ValueError(f"the sweep has no runs of filter {filter_name!r}")

    def key(margin: float) -> tuple[float, float, float]:
        runs, collisions, successes = pooled[margin]
        return collisions / runs, -successes / runs, margin

    best = min(pooled, key=key)
    runs, collisions, successes = pooled[best]
    return {"margin": best, "runs": runs, "collisions": collisions, "successes": successes}
