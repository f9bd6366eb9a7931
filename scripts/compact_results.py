"""Compact an `orncbf evaluate` results.json, or an `orncbf diagnose` diagnosis.json, for committing
under docs/evaluation/.

Of a results.json it keeps what every number in the docs is computed from: the spec, the filters
and their sources (checkpoint, margin), the machine, the wall time, the summary (rates with 95 %
intervals) and, per run, its scenario, filter, outcome, time, least clearance and least h; it
drops the per-tick series and the per-run timings. Of a diagnosis.json (it holds "collisions") it
keeps everything, each per-observation reading as a row of the fields named once in
"reading_fields", h and V rounded to 0.1 mm, written without indentation.

    python scripts/compact_results.py RUN_DIR/results.json docs/evaluation/safety/NAME.json
    python scripts/compact_results.py DIAGNOSIS_DIR/diagnosis.json docs/evaluation/mpc/NAME.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

KEPT_RECORD = ("outcome", "time_s", "min_clearance_m", "h_min", "mpc")  # mpc: the planner's solve counts and times
READING_DIGITS = 4  # h, V (m) to 0.1 mm; observation times (multiples of 5 ms and more) exactly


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


def compact_diagnosis(document: dict) -> dict:
    """A diagnosis.json with every field; each reading a row of `reading_fields` (named once, at the
    top), its floats rounded (`READING_DIGITS`)."""
    fields = list(next((c["readings"][0] for c in document["collisions"] if c["readings"]), {}))

    def row(reading: dict) -> list:
        return [round(v, READING_DIGITS) if isinstance(v, float) else v for v in (reading[f] for f in fields)]

    collisions = [{**c, "readings": [row(r) for r in c["readings"]]} for c in document["collisions"]]
    return {**document, "reading_fields": fields, "collisions": collisions}


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: compact_results.py RESULTS_JSON|DIAGNOSIS_JSON OUT_JSON", file=sys.stderr)
        return 2
    source, target = (Path(a) for a in argv)
    document = json.loads(source.read_text())
    compacted = compact_diagnosis(document) if "collisions" in document else compact(document)
    target.write_text(json.dumps(compacted, indent=None, allow_nan=False) + "\n")
    print(f"wrote {target} ({target.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
