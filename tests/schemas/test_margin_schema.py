"""The margin in `GET /v1/model` (`schemas.serving.ModelInfo`) is the library's `SafetyMargin`
itself: the HTTP schema takes its fields and their docstrings, and validating it runs the
library's checks, so the contract is written once (`orncbf.checkpoints.margin`)."""

import dataclasses

import pytest
from pydantic import TypeAdapter, ValidationError

from orncbf.checkpoints.margin import MarginSamples, SafetyMargin
from schemas.serving import ModelInfo

MARGIN = SafetyMargin(
    delta=0.05, epsilon=0.01, confidence=0.95, nodes=600, false_safe=2, upper_bound=0.009, costmaps=3,
    samples=MarginSamples(store="/stores/x", split="val", observations=24),
)  # fmt: skip


def test_the_http_schema_of_the_margin_is_the_library_record() -> None:
    assert ModelInfo.model_fields["margin"].annotation == SafetyMargin | None
    schema = ModelInfo.model_json_schema()["$defs"]
    for record in (SafetyMargin, MarginSamples):
        properties = schema[record.__name__]["properties"]
        assert list(properties) == [f.name for f in dataclasses.fields(record)]
        undocumented = [
            name for name, field in properties.items() if "$ref" not in field and "description" not in field
        ]
        assert not undocumented, f"{record.__name__}: give these fields a docstring: {undocumented}"
    assert "in (0, 1)" in schema["SafetyMargin"]["properties"]["epsilon"]["description"]


def test_pydantic_reads_the_json_of_to_dict_back_and_runs_the_library_checks() -> None:
    adapter = TypeAdapter(SafetyMargin)
    assert adapter.validate_python(MARGIN.to_dict()) == MARGIN == SafetyMargin.from_dict(MARGIN.to_dict())
    assert adapter.dump_python(MARGIN, mode="json") == MARGIN.to_dict()
    with pytest.raises(ValidationError, match="upper_bound = 0.02 exceeds epsilon = 0.01"):
        adapter.validate_python({**MARGIN.to_dict(), "upper_bound": 0.02})
    with pytest.raises(ValidationError, match="observations = 0 must be >= 1"):
        adapter.validate_python({**MARGIN.to_dict(), "samples": {"store": "s", "split": "all", "observations": 0}})
