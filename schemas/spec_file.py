"""Reading a spec, once, at the edge: `read_spec_file` turns a .yaml/.yml/.json file into a
mapping, `validate_spec` turns a mapping into a model or a `SpecError` that lists every
problem, one line each (`schemas.problems`). YAML booleans: see `schemas.base`.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from schemas.problems import describe_problems

SPEC_SUFFIXES = (".yaml", ".yml", ".json")

Model = TypeVar("Model", bound=BaseModel)


class SpecError(ValueError):
    """An unreadable or invalid spec; `problems` holds one line per problem."""

    kind: ClassVar[str] = "spec"

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        label = self.kind if source is None else f"{self.kind} {source}"
        if len(self.problems) == 1:
            super().__init__(f"{label}: {self.problems[0]}")
        else:
            lines = "".join(f"\n  - {problem}" for problem in self.problems)
            super().__init__(f"{label}: {len(self.problems)} problems{lines}")


def read_spec_file(path: str | Path, error: type[SpecError] = SpecError) -> dict[str, Any]:
    """The mapping of fields in a .yaml, .yml or .json file, or `error` saying why there is none."""
    path = Path(path)
    suffix = path.suffix.lower()

    def refuse(problem: str) -> SpecError:
        return error([problem], source=str(path))

    if suffix not in SPEC_SUFFIXES:
        raise refuse(f"file type {path.suffix or '(none)'!r}: a spec is one of {list(SPEC_SUFFIXES)}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as problem:
        reason = problem.strerror if isinstance(problem, OSError) and problem.strerror else problem
        raise refuse(f"cannot read the file ({reason})") from None
    if not text.strip():
        raise refuse("the file is empty; a spec is a mapping of fields ({} takes every default)")
    try:
        data = json.loads(text) if suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as problem:
        raise refuse(f"not valid {suffix[1:].upper()}: {str(problem).splitlines()[0]}") from None
    if data is None:  # YAML comments alone
        raise refuse("the file holds no fields; a spec is a mapping of fields ({} takes every default)")
    if not isinstance(data, dict):
        raise refuse(f"the top level must be a mapping of fields, got {type(data).__name__}")
    return data


def validate_spec(
    model: type[Model], data: Any, error: type[SpecError] = SpecError, source: str | None = None
) -> Model:
    """`data` (a mapping, as from `read_spec_file`) as a `model`, or `error` listing every problem."""
    if not isinstance(data, dict):
        raise error([f"the top level must be a mapping of fields, got {type(data).__name__}"], source=source)
    try:
        return model.model_validate(data)
    except ValidationError as problems:
        raise error(describe_problems(problems, model), source=source) from None
