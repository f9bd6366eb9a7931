"""A datagen job with `source: scenes` on a real local Ray cluster stores the sensor's crops of
evaluation worlds, and `orncbf datagen check` reports a bad scenes spec in one line per problem."""

from pathlib import Path

import numpy as np
import pytest
import ray
import yaml
import zarr

from orncbf.costmaps.scenes import SceneCropper
from orncbf.sim import Sensor
from orncbf.store import DatasetReader
from orncbf_cli.main import main
from pipelines.datagen.job import run_job
from pipelines.datagen.validation import load_spec, parse_spec
from schemas.datagen import JobSpecError
from tests.pipelines.datagen_stores import spec_data

SPECS = Path(__file__).resolve().parents[2] / "specs" / "evaluate"
SCENES = {"source": "scenes", "count": 2, "size_m": 2.4, "resolution": 0.12, "world": {"kind": "warehouse"}}

pytestmark = pytest.mark.filterwarnings("ignore:os.fork\\(\\) was called:RuntimeWarning")


@pytest.fixture(scope="module")
def cluster() -> str:
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, object_store_memory=256 * 1024**2, log_to_driver=False
    )
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def test_a_scenes_job_stores_what_the_sensor_sees_at_each_pose(cluster, tmp_path) -> None:
    # one solve per costmap (no augmentation) and a short horizon: the store, not the values, is checked
    data = spec_data("dubins_tiny", costmaps=SCENES, augment="none", **{"shards.size": 1, "solver.max_time": 4.0})
    spec = parse_spec({**data, "name": "scenes_tiny"})
    report = run_job(spec, str(tmp_path / "store"), workers=1, progress=False)  # one worker: one compile
    assert report.complete and report.samples_written == 2 and not report.failures
    assert len(DatasetReader(tmp_path / "store")) == 2
    stored = zarr.open_group(tmp_path / "store", mode="r")["occupancy"][:]
    cropper, sensor = SceneCropper(spec.costmaps), Sensor(cells=(20, 20), resolution=0.12)
    for k in range(2):
        world, pose = cropper.scene(k, spec.seed)
        np.testing.assert_array_equal(stored[k], sensor.observe(world, pose, heading=0.0).occupancy)
    assert stored.any() and not stored.all()


@pytest.mark.parametrize(
    "name", ["datagen_ground_robot_scenes_1000", "datagen_quadcopter_scenes_small", "datagen_quadcopter_scenes_640"]
)
def test_the_scenes_presets_validate_with_the_evaluation_worlds(name) -> None:
    spec = load_spec(SPECS / f"{name}.yaml")
    evaluation = yaml.safe_load((SPECS / ("ground_robot.yaml" if "ground" in name else "quadcopter.yaml")).read_text())
    world = evaluation["sets"][0]["world"]
    assert spec.costmaps.world.model_dump(exclude_unset=True) == world  # the in-domain world, as written there
    assert spec.grid.shape[:2] == (spec.costmaps.cells, spec.costmaps.cells)


def test_bad_scenes_specs_are_listed_and_check_exits_2(tmp_path, capsys) -> None:
    bad = {**SCENES, "world": {"kind": "warehouse", "lenght": 3.0}, "robot_radius": 4.9}
    with pytest.raises(JobSpecError) as caught:
        parse_spec(spec_data("dubins_tiny", costmaps=bad))
    assert caught.value.problems == [
        "costmaps.world.lenght: unknown field; accepted: ['blocking', 'box_size', 'boxes', 'clearance', "
        "'gap', 'heading_spread_deg', 'kind', 'lateral', 'length', 'rack_depth', 'rack_length', 'racks', 'start_x', "
        "'wall_thickness', 'width'] (got 3.0)"
    ]
    for world, expected in [
        ({"length": 3.0}, "costmaps.world.kind: required, one of ['forest', 'warehouse']"),
        ({"kind": "moon"}, "costmaps.world.kind: got 'moon', expected one of ['forest', 'warehouse']"),
    ]:
        with pytest.raises(JobSpecError) as caught:
            parse_spec(spec_data("dubins_tiny", costmaps={**SCENES, "world": world}))
        assert caught.value.problems == [expected]

    path = tmp_path / "scenes.yaml"
    path.write_text(yaml.safe_dump(spec_data("dubins_tiny", costmaps={**SCENES, "robot_radius": 4.9})))
    assert main(["datagen", "check", str(path)]) == 2
    error = capsys.readouterr().err
    assert "costmaps.world: costmap 0: no free pose in 2000 draws" in error and "robot_radius = 4.9 m" in error
