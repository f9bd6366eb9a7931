"""Every spec committed under specs/ and shipped as the quickstart's package data is valid for the
command it is written for: a user who runs one of them meets no spec error."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipelines.datagen.validation import parse_spec
from schemas.evaluation import parse_evaluation_spec
from schemas.spec_file import read_spec_file
from schemas.train import parse_train_spec

ROOT = Path(__file__).resolve().parents[2]
SPECS = sorted([*(ROOT / "specs").rglob("*.yaml"), *(ROOT / "orncbf_cli" / "quickstart_specs").glob("*.yaml")])


def kind(data: dict) -> str:
    """Which command a spec is for, by the fields only that command's schema has."""
    if "sets" in data or "filters" in data:
        return "evaluate"
    if "variant" in data or "epochs" in data:
        return "train"
    return "datagen"


def test_specs_of_every_kind_are_found() -> None:
    kinds = [kind(read_spec_file(path)) for path in SPECS]
    assert all(kinds.count(k) >= 3 for k in ("datagen", "train", "evaluate")), kinds


@pytest.mark.parametrize("path", SPECS, ids=[str(p.relative_to(ROOT)) for p in SPECS])
def test_the_committed_spec_is_valid(path: Path) -> None:
    data = read_spec_file(path)
    parse = {"evaluate": parse_evaluation_spec, "train": parse_train_spec, "datagen": parse_spec}[kind(data)]
    parse(data, str(path))  # raises, naming the field, on any problem
