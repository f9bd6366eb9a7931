"""The trainer imports a store's dynamics only behind the server's gate (`allow_dynamics_import`)."""

import json
import shutil
import textwrap

import pytest
import zarr

from orncbf.training.geometry import DatasetGeometryError, store_dynamics
from orncbf_cli.main import main
from tests.orncbf.training_stores import cached_training_store, tiny_spec

PLANTED = textwrap.dedent(
    """
    import pathlib
    pathlib.Path(__file__).with_name("imported.marker").write_text("the store's code ran")
    from orncbf.dynamics import DubinsCar

    class PlantedCar(DubinsCar):
        pass
    """
)


@pytest.fixture
def planted_store(tmp_path, monkeypatch):
    """A copy of a real training store whose spec names `planted_robot:PlantedCar`, importable from tmp_path."""
    (tmp_path / "planted_robot.py").write_text(PLANTED)
    monkeypatch.syspath_prepend(str(tmp_path))
    store = tmp_path / "store"
    shutil.copytree(cached_training_store(), store)
    root = zarr.open_group(str(store), mode="r+")
    spec = root.attrs["spec"]
    spec["dynamics"]["name"] = "planted_robot:PlantedCar"
    root.update_attributes({"spec": spec})
    return store


def test_an_import_path_in_a_store_is_refused_before_it_is_imported(tmp_path, planted_store, capsys):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(tiny_spec(epochs=1)))
    out = tmp_path / "run"
    assert main(["train", str(spec), "--store", str(planted_store), "--out", str(out)]) == 2
    error = capsys.readouterr().err
    assert "names dynamics 'planted_robot:PlantedCar' by import path" in error
    assert "--allow-dynamics-import" in error and error.count("\n") == 1
    assert not (tmp_path / "imported.marker").exists() and not out.exists()

    assert main(["train", str(spec), "--store", str(planted_store), "--out", str(out), "--allow-dynamics-import"]) == 0
    assert (tmp_path / "imported.marker").exists() and (out / "last").is_dir()


def test_the_library_gate_refuses_by_default():
    with pytest.raises(DatasetGeometryError, match=r"by import path; loading it would import that code"):
        store_dynamics({"dynamics": {"name": "planted_robot:PlantedCar", "parameters": {}}})
    assert store_dynamics({"dynamics": {"name": "dubins_car", "parameters": {}}}).name == "dubins_car"
