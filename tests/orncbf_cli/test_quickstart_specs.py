"""The quickstart's specs are package data of `orncbf_cli`: importlib.resources finds them
(tests/packaging checks that the wheel ships them and that they resolve outside a checkout),
the quickstart reads them when no --specs is given, and each is accepted by the command
the quickstart runs it with."""

import argparse
from importlib import resources

from orncbf_cli import quickstart
from orncbf_cli.main import main
from pipelines.evaluation.cli import load_spec as load_evaluation_spec
from pipelines.training.cli import load_spec as load_train_spec

PACKAGED = resources.files("orncbf_cli") / "quickstart_specs"


def test_the_specs_resolve_through_importlib_resources():
    assert {entry.name for entry in PACKAGED.iterdir() if entry.is_file()} == set(quickstart.SPEC_FILES)
    for name in quickstart.SPEC_FILES:
        assert (PACKAGED / name).read_text().strip()


def test_without_specs_the_quickstart_runs_the_packaged_ones_and_each_step_accepts_its_spec(capsys):
    parser = argparse.ArgumentParser()
    quickstart.add_arguments(parser)
    args = parser.parse_args(["--out", "unused"])
    with quickstart.specs_folder(args.specs) as folder:
        for name in quickstart.SPEC_FILES:
            assert (folder / name).read_bytes() == (PACKAGED / name).read_bytes()
        assert main(["datagen", "check", str(folder / "datagen.yaml")]) == 0
        assert '"samples": 8000' in capsys.readouterr().out  # 1,000 costmaps × 8 symmetries
        assert load_train_spec(folder / "train.yaml", None).name == "quickstart_orn"
        assert load_evaluation_spec(folder / "evaluate.yaml").name == "quickstart_ground_robot"
