"""Compact an `orncbf evaluate` results.json for committing under docs/evaluation/.

Keeps what every number in the docs is computed from: the spec, the filters and their sources
(checkpoint, margin), the machine, the wall time, the summary (rates with 95 % intervals) and,
per run, its scenario, filter, outcome, time, least clearance and least h; drops the per-tick
series and the per-run timings.

    python scripts/compact_results.py RUN_DIR/results.json docs/evaluation/safety/NAME.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

KEPT_RECORD = ("outcome", "time_s", "min_clearance_m", "h_min", "mpc")  # mpc: the planner's solve counts and times


def compact(document: dict) -> dict:
    out = {key: document[key] for key in ("spec", "filters", "sources", "machine", "wall_seconds", "summary")}
    out["runs"] = [
        {
            "set": run["set"],
            "index": run["index"],
            "filter": run["filter"],
            "record": {key: run["record"][key] for key in KEPT_RECORD if key in run["record"]},
        }
        for run in document["runs"]
    ]
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: compact_results.py RESULTS_JSON OUT_JSON", file=sys.stderr)
        return 2
    source, target = (Path(a) for a in argv)
    target.write_text(json.dumps(compact(json.loads(source.read_text())), indent=None, allow_nan=False) + "\n")
    print(f"wrote {target} ({target.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
