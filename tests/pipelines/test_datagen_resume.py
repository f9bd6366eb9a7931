"""Resume: only what decides the stored bytes identifies a store; solver package versions are compared."""

import json

import pytest
import yaml
import zarr

from orncbf.store import DatasetReader, StoreError, create_store
from orncbf.store.attributes import package_versions
from orncbf_cli.main import main
from pipelines.datagen.job import open_job_store
from pipelines.datagen.plan import JobPlan
from pipelines.datagen.validation import load_spec, parse_spec
from schemas.datagen import UNHASHED_FIELDS
from tests.pipelines.test_datagen_spec import SPECS


def tiny_plan(**changes) -> JobPlan:
    data = yaml.safe_load((SPECS / "dubins_tiny.yaml").read_text())
    for key, value in changes.items():
        data[key] = {**data.get(key, {}), **value} if isinstance(value, dict) else value
    return JobPlan.from_spec(parse_spec(data))


def test_changing_workers_or_the_name_resumes_the_same_store(tmp_path) -> None:
    store = tmp_path / "store"
    open_job_store(tiny_plan(), str(store))
    for changed in (
        tiny_plan(workers={"max_retries": 7}),
        tiny_plan(workers={"num_cpus": 2, "jax_threads": 2}),
        tiny_plan(name="renamed"),
    ):
        assert open_job_store(changed, str(store)).pending_shards() == [0, 1, 2, 3]
        assert changed.spec_identity_hash == tiny_plan().spec_identity_hash
    # what decides the bytes still refuses: the seed, and the shard size (the layout)
    with pytest.raises(StoreError, match=r"different spec .* seed: stored 0, given 1"):
        open_job_store(tiny_plan(seed=1), str(store))
    with pytest.raises(StoreError, match=r"shards: stored \{\"size\": 2\}, given \{\"size\": 4\}"):
        open_job_store(tiny_plan(shards={"size": 4}), str(store))
    with pytest.raises(StoreError, match=r"workers: stored \{\"num_gpus\": 0.0\}, given \{\"num_gpus\": 1.0\}"):
        open_job_store(tiny_plan(workers={"num_gpus": 1}), str(store))  # GPU numerics differ


def test_a_store_hashed_over_its_whole_spec_resumes_too(tmp_path) -> None:
    """Stores written before the identity left out `workers` carry the hash of the whole spec."""
    plan = tiny_plan()
    create_store(tmp_path / "old", plan.layout, plan.spec_data)  # the whole spec hashed, no unhashed keys
    assert open_job_store(tiny_plan(workers={"max_retries": 0}), str(tmp_path / "old")).pending_shards()


def test_a_store_made_before_the_boundary_field_resumes(tmp_path) -> None:
    """The spec such a store holds has no `solver.position_boundary`: a spec leaving it out, or
    giving the default, is the same dataset; another boundary is another."""
    plan = tiny_plan()
    before = plan.spec_data
    before["solver"] = {key: before["solver"][key] for key in ("accuracy", "tolerance", "window", "max_time")}
    create_store(tmp_path / "old", plan.layout, before, unhashed_keys=UNHASHED_FIELDS)
    for same in (tiny_plan(), tiny_plan(solver={"position_boundary": "away_from_zero"})):
        assert open_job_store(same, str(tmp_path / "old")).pending_shards() == [0, 1, 2, 3]
    with pytest.raises(StoreError, match=r'different spec .* solver: .*given \{.*"position_boundary": "constant"'):
        open_job_store(tiny_plan(solver={"position_boundary": "constant"}), str(tmp_path / "old"))


def test_a_store_records_its_boundary_and_refuses_another(tmp_path) -> None:
    store = tmp_path / "store"
    constant = tiny_plan(solver={"position_boundary": "constant"})
    open_job_store(constant, str(store))
    reader = DatasetReader(store)
    assert reader.spec["solver"]["position_boundary"] == "constant"
    assert reader.attributes["spec_hash"] == constant.spec_identity_hash
    assert open_job_store(tiny_plan(solver={"position_boundary": "constant"}), str(store)).pending_shards()
    stored = '"position_boundary": "constant"'
    for other, given in (
        (tiny_plan(), 'given {"accuracy": "high", "max_time": 20.0, "tolerance"'),  # the default: no key
        (tiny_plan(solver={"position_boundary": "along_failure"}), '"position_boundary": "along_failure"'),
    ):
        with pytest.raises(StoreError) as refused:
            open_job_store(other, str(store))
        message = str(refused.value)
        assert "different spec" in message and "solver: stored {" in message and stored in message
        assert given in message


def pretend_written_with(store, **versions) -> None:
    root = zarr.open_group(str(store), mode="r+")
    root.update_attributes({"package_versions": {**root.attrs["package_versions"], **versions}})


def test_other_solver_versions_are_refused_unless_allowed(tmp_path) -> None:
    store = tmp_path / "store"
    open_job_store(tiny_plan(), str(store))
    pretend_written_with(store, jax="0.0.1", hj_reachability="0.0.2")
    installed = package_versions()
    with pytest.raises(StoreError) as refused:
        open_job_store(tiny_plan(), str(store))
    message = str(refused.value)
    assert f"jax: stored 0.0.1, installed {installed['jax']}" in message
    assert f"hj_reachability: stored 0.0.2, installed {installed['hj_reachability']}" in message
    assert "--allow-version-change" in message
    open_job_store(tiny_plan(), str(store), allow_version_change=True)
    changes = DatasetReader(store).attributes["version_changes"]
    assert changes[-1]["from"]["jax"] == "0.0.1" and changes[-1]["to"]["jax"] == installed["jax"]
    open_job_store(tiny_plan(), str(store))  # the store now records the installed versions


def test_the_cli_refuses_a_version_change_with_one_line_and_exit_2(tmp_path, capsys) -> None:
    store = tmp_path / "store"
    open_job_store(tiny_plan(), str(store))
    pretend_written_with(store, jax="0.0.1")
    spec = SPECS / "dubins_tiny.yaml"
    assert main(["datagen", "run", str(spec), "--store", str(store), "--in-process", "--no-progress"]) == 2
    error = capsys.readouterr().err
    assert "jax: stored 0.0.1" in error and "Traceback" not in error
    assert load_spec(spec).name == json.loads(json.dumps(DatasetReader(store).spec))["name"]
