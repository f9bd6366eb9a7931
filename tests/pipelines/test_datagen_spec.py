"""The datagen job spec: every problem listed at once, paper defaults, canonical hashing, exit code 2."""

import json
from pathlib import Path

import pytest
import yaml

from orncbf.store.attributes import spec_hash
from orncbf_cli.main import main
from pipelines.datagen.plan import JobPlan
from pipelines.datagen.validation import load_spec, parse_spec
from schemas.datagen import UNHASHED_FIELDS, JobSpec, JobSpecError
from schemas.solver import SolverSpec

SPECS = Path(__file__).resolve().parents[2] / "specs"


def problems_of(data: dict) -> list[str]:
    with pytest.raises(JobSpecError) as caught:
        parse_spec(data)
    return caught.value.problems


def test_every_problem_is_listed_with_field_value_and_what_is_accepted() -> None:
    problems = problems_of(
        {
            "name": "",
            "dynamics": {"name": "dubins_car", "parameters": {"speed": -1.0}},
            "grid": {"shape": [20, 20, 10, 4], "patch": [7, 8]},
            "costmaps": {"source": "forest", "count": 4, "size_m": 2.4, "resolution": 0.1},
            "augment": "rotations",
            "solver": {"accuracy": "ultra", "tolerance": 0},
            "shards": {"size": 0},
            "workers": {"num_gpus": -1},
            "colour": "blue",
        }
    )
    expected = [
        ("name", "''"),
        ("augment", "'rotations'"),
        ("solver.accuracy", "'very_high'"),  # the accepted values are listed
        ("solver.tolerance", "greater than 0"),
        ("shards.size", "greater than or equal to 1"),
        ("workers.num_gpus", "-1"),
        ("colour", "accepted: ['augment', 'costmaps'"),
        ("dynamics", "speed must be > 0"),
        ("grid.patch", "parity"),
        ("grid.shape = [20, 20, 10, 4]", "cells per side"),
    ]
    for field, detail in expected:
        assert any(p.startswith(field) and detail in p for p in problems), (field, detail, problems)
    assert len(problems) == len(expected), problems


def test_cross_checks_run_on_the_sections_that_parse() -> None:
    problems = problems_of(
        {
            "name": "x",
            "dynamics": {"name": "double_integrator_2d"},
            "grid": {"shape": [20, 20, 7]},  # 3 node counts for 4 states
            "costmaps": {"source": "forest", "count": 0, "size_m": 2.0, "resolution": 0.1},
        }
    )
    assert any(p.startswith("grid.shape = [20, 20, 7] has 3 node counts") and "vx" in p for p in problems)
    assert any(p.startswith("costmaps.count") for p in problems)
    assert not any("cells per side" in p for p in problems)  # the costmaps did not parse: no cells to compare


def test_user_dynamics_must_import_and_files_must_load(tmp_path) -> None:
    problems = problems_of(
        {
            "name": "x",
            "dynamics": {"name": "no_such_package.robots:Robot"},
            "grid": {"shape": [20, 20, 8]},
            "costmaps": {
                "source": "files",
                "count": 1,
                "size_m": 2.0,
                "resolution": 0.1,
                "paths": [str(tmp_path / "a.npy")],
            },
        }
    )
    assert any(p.startswith("dynamics") and "cannot import module 'no_such_package.robots'" in p for p in problems)
    assert any(p.startswith("costmaps.paths") and "no such file" in p for p in problems)


def test_a_user_dynamics_class_needs_its_grid_and_costmaps() -> None:
    problems = problems_of({"name": "x", "dynamics": {"name": "orncbf.dynamics:DubinsCar"}})
    assert sorted(problems) == ["costmaps: required, but missing", "grid: required, but missing"]


def test_defaults_are_the_paper_presets() -> None:
    dubins = load_spec(SPECS / "dubins_warehouse_paper.yaml")
    assert parse_spec({"name": "dubins_warehouse_paper"}) == dubins
    quadcopter = load_spec(SPECS / "double_integrator_forest_paper.yaml")
    # the one value the preset's file does not take from the defaults: edges that let the solve converge
    defaults = parse_spec({"name": quadcopter.name, "dynamics": {"name": "double_integrator_2d"}})
    assert defaults.solver == SolverSpec() and quadcopter.solver == SolverSpec(position_boundary="along_failure")
    assert defaults.model_copy(update={"solver": quadcopter.solver}) == quadcopter
    given_edges = {**defaults.model_dump(mode="json"), "solver": {"position_boundary": "along_failure"}}
    assert parse_spec(given_edges) == quadcopter
    for spec, shape, cells, resolution, costmaps, solves in (
        (dubins, (100, 100, 30), 100, 0.06, 2500, 2),
        (quadcopter, (80, 80, 20, 20), 80, 0.075, 2000, 1),
    ):
        plan = JobPlan.from_spec(spec)
        assert spec.grid.shape == shape and spec.grid.patch == (16, 16)
        assert spec.costmaps.cells == cells and spec.costmaps.resolution == resolution
        assert plan.layout.num_samples == 8 * costmaps
        assert plan.solves_per_costmap == solves


@pytest.mark.parametrize("name", ["dubins_tiny", "double_integrator_tiny"])
def test_tiny_presets_are_valid(name: str) -> None:
    plan = JobPlan.from_spec(load_spec(SPECS / f"{name}.yaml"))
    assert plan.spec.solver.accuracy == "high"
    assert plan.layout.num_shards >= 2


def test_the_hash_does_not_depend_on_format_key_order_or_written_out_defaults(tmp_path) -> None:
    data = yaml.safe_load((SPECS / "dubins_tiny.yaml").read_text())
    shuffled = dict(reversed(list(data.items())))
    (tmp_path / "spec.json").write_text(json.dumps(shuffled))
    spec = load_spec(SPECS / "dubins_tiny.yaml")
    again = load_spec(tmp_path / "spec.json")
    assert spec_hash(spec.model_dump(mode="json")) == spec_hash(again.model_dump(mode="json"))
    without_parameters = {**data, "dynamics": {"name": "dubins_car", "parameters": {"speed": 0.4}}}
    assert parse_spec(without_parameters) == spec  # max_turn_rate 0.5 is the default, written out on load
    changed = {**data, "seed": 1}
    assert spec_hash(parse_spec(changed).model_dump(mode="json")) != spec_hash(spec.model_dump(mode="json"))


# Computed by the code before `solver.position_boundary` existed (main at c69b9ae, each spec's
# `JobPlan.spec_identity_hash`): a spec that leaves the field out must keep its hash, or no store
# made before it would resume. A change of defaults that changes these changes every store's identity.
HASHES_BEFORE_THE_BOUNDARY_FIELD = {
    "sha256:c9f7df8fdcf46da4dac22e0c6532666ac072c2d48c2900755959c681124620dc": {"name": "dubins_paper"},
    "sha256:a618c1f7a704bca886c17ad5849896e2b86efd004eda19f93662a21514d7a3a4": {
        "name": "double_integrator_paper",
        "dynamics": {"name": "double_integrator_2d"},
    },
    "sha256:2c802161c8198177b1a25b5bfeb6b648cc33ae1c96e0ca2e4382f634c2a02f07": {
        "name": "double_integrator_small",
        "dynamics": {"name": "double_integrator_2d", "parameters": {"max_speed": 1.0}},
        "grid": {"shape": [16, 16, 7, 7], "patch": [8, 8]},
        "costmaps": {
            "source": "forest", "count": 4, "size_m": 2.4, "resolution": 0.15, "radius": 0.25, "count_per_map": 4,
        },
        "solver": {"tolerance": 2e-3, "max_time": 10.0},
        "shards": {"size": 2},
    },
}  # fmt: skip


@pytest.mark.parametrize("recorded", list(HASHES_BEFORE_THE_BOUNDARY_FIELD))
def test_a_spec_without_the_boundary_or_with_its_default_hashes_as_before_the_field(recorded: str) -> None:
    data = HASHES_BEFORE_THE_BOUNDARY_FIELD[recorded]
    assert JobPlan.from_spec(parse_spec(data)).spec_identity_hash == recorded
    default = {**data, "solver": {**data.get("solver", {}), "position_boundary": "away_from_zero"}}
    written_out = JobPlan.from_spec(parse_spec(default))
    assert written_out.spec_identity_hash == recorded and written_out.settings.position_boundary == "away_from_zero"


def test_another_boundary_is_stored_and_hashed() -> None:
    data = HASHES_BEFORE_THE_BOUNDARY_FIELD["sha256:2c802161c8198177b1a25b5bfeb6b648cc33ae1c96e0ca2e4382f634c2a02f07"]
    hashes = set()
    for boundary in ("constant", "along_failure"):
        plan = JobPlan.from_spec(parse_spec({**data, "solver": {**data["solver"], "position_boundary": boundary}}))
        assert plan.spec_data["solver"]["position_boundary"] == boundary == plan.settings.position_boundary
        # the hash is that of the stored dump, key and all
        assert plan.spec_identity_hash == spec_hash(plan.spec_data, UNHASHED_FIELDS)
        hashes.add(plan.spec_identity_hash)
    assert len(hashes) == 2 and not hashes & set(HASHES_BEFORE_THE_BOUNDARY_FIELD)


def test_a_bad_boundary_is_one_line_with_what_is_accepted() -> None:
    assert problems_of({"name": "x", "solver": {"position_boundary": "zero_gradient"}}) == [
        "solver.position_boundary: Input should be 'away_from_zero', 'constant' or 'along_failure' "
        "(got 'zero_gradient')"
    ]
    assert problems_of({"name": "x", "solver": {"accuracy": "medium", "position_boundary": "constant"}}) == [
        "solver.position_boundary: with accuracy 'medium' only 'away_from_zero' is accepted; "
        "'constant' and 'along_failure' need accuracy 'high' (orncbf's WENO3) (got 'constant')"
    ]


def test_unreadable_files_are_spec_errors(tmp_path) -> None:
    (tmp_path / "broken.yaml").write_text("name: [unclosed\n")
    (tmp_path / "list.json").write_text("[1, 2]")
    for path, message in (
        (tmp_path / "broken.yaml", "not valid YAML"),
        (tmp_path / "list.json", "must be a mapping"),
        (tmp_path / "spec.toml", "a spec is one of"),
        (tmp_path / "missing.yaml", "cannot read"),
    ):
        with pytest.raises(JobSpecError, match=message):
            load_spec(path)


def test_an_invalid_spec_exits_2_before_any_work(tmp_path, capsys) -> None:
    spec = tmp_path / "bad.yaml"
    spec.write_text(yaml.safe_dump({"name": "bad", "grid": {"shape": [3, 3, 3]}, "seed": -1}))
    store = tmp_path / "store"
    assert main(["datagen", "run", str(spec), "--store", str(store)]) == 2
    error = capsys.readouterr().err
    assert "3 problems" in error and "seed" in error and "grid.shape" in error and "grid.patch" in error
    assert not store.exists()  # nothing was created


def test_check_prints_the_hash_and_sizes(capsys) -> None:
    assert main(["datagen", "check", str(SPECS / "dubins_tiny.yaml")]) == 0
    summary = json.loads(capsys.readouterr().out)
    spec = load_spec(SPECS / "dubins_tiny.yaml")
    assert summary["spec_hash"] == spec_hash(spec.model_dump(mode="json"), UNHASHED_FIELDS)
    assert summary["samples"] == 8 * spec.costmaps.count
    assert summary["value_patch_shape"] == [8, 8, 18]


def test_job_spec_is_frozen_and_strict() -> None:
    spec = JobSpec(name="x")
    with pytest.raises(ValueError):
        JobSpec.model_validate({**spec.model_dump(), "extra": 1})
    with pytest.raises(ValueError):
        spec.seed = 2  # type: ignore[misc]
