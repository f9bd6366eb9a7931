"""scripts/compact_results.py: what a committed results file keeps of an `orncbf evaluate` run."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "compact_results.py"


def load_script():
    spec = importlib.util.spec_from_file_location("compact_results", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def document() -> dict:
    mpc = {"planner": "sdf_mpc", "horizon": 5, "solves": 52, "fallbacks": 17, "solve_ms_p99": 17.4}
    record = {"outcome": "collision", "time_s": 2.6, "min_clearance_m": -0.002, "h_min": None, "mpc": mpc,
              "h_series": [0.5, 0.1], "filter_us_mean": 38.0}  # fmt: skip
    return {"spec": {"name": "sweep"}, "filters": ["sdf_mpc@N5"], "sources": {}, "machine": {"cpus": 2},
            "wall_seconds": 144.3, "summary": {"warehouse": {}}, "extra": "dropped",
            "runs": [{"set": "warehouse", "index": 3, "filter": "sdf_mpc@N5", "record": record,
                      "timings": [1.0]}]}  # fmt: skip


def test_keeps_the_outcomes_and_the_planners_solve_figures_and_drops_the_series(tmp_path):
    source, target = tmp_path / "results.json", tmp_path / "compact.json"
    source.write_text(json.dumps(document()))
    assert load_script().main([str(source), str(target)]) == 0
    compact = json.loads(target.read_text())
    assert set(compact) == {"spec", "filters", "sources", "machine", "wall_seconds", "summary", "runs"}
    (run,) = compact["runs"]
    assert run == {"set": "warehouse", "index": 3, "filter": "sdf_mpc@N5", "record": {
        "outcome": "collision", "time_s": 2.6, "min_clearance_m": -0.002, "h_min": None,
        "mpc": document()["runs"][0]["record"]["mpc"]}}  # fmt: skip


def test_a_diagnosis_keeps_every_field_and_its_readings_rounded(tmp_path):
    reading = {"time": 6.6000000000000005, "h": -0.308621571441, "oracle_value": 0.21775660836, "infeasible_ticks": 10,
               "obstacle_visible": True, "planner_fallbacks": 1}  # fmt: skip
    collision = {"set": "warehouse", "index": 5, "filter": "orn+sdf_mpc@N5", "cause": "inside_margin",
                 "collision_time": 8.040000000000001, "planner_fallbacks": 16, "readings": [reading]}  # fmt: skip
    diagnosis = {"results": "runs/sweep/results.json", "filter": "orn+sdf_mpc", "margin": 0.12,
                 "counts": {"inside_margin": 1}, "collisions": [collision]}  # fmt: skip
    source, target = tmp_path / "diagnosis.json", tmp_path / "compact.json"
    source.write_text(json.dumps(diagnosis, indent=1))
    assert load_script().main([str(source), str(target)]) == 0
    compact = json.loads(target.read_text())

    def without(record: dict, key: str) -> dict:
        return {k: v for k, v in record.items() if k != key}

    assert without(without(compact, "collisions"), "reading_fields") == without(diagnosis, "collisions")
    (kept,) = compact["collisions"]
    assert without(kept, "readings") == without(collision, "readings")
    (row,) = kept["readings"]
    assert dict(zip(compact["reading_fields"], row, strict=True)) == {
        **reading,
        "time": 6.6,
        "h": -0.3086,
        "oracle_value": 0.2178,
    }
    assert target.stat().st_size < source.stat().st_size


def test_a_wrong_number_of_arguments_is_a_usage_error(capsys):
    assert load_script().main(["only-one"]) == 2
    assert "usage" in capsys.readouterr().err
