"""The one error formatter: each pydantic problem on one line, naming the field path as the
user wrote it, what is wrong and what is accepted (`field.path: what is wrong (got value)`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pydantic import BaseModel, ValidationError

from schemas.annotations import inner, is_model, tagged_member, union_members, union_tags, unwrapped
from schemas.base import YAML_BOOLEAN

SHOWN_INPUT_CHARS = 120  # a value longer than this is cut in a message


def describe_problems(error: ValidationError, model: type[BaseModel] | None = None, flags: bool = False) -> list[str]:
    """Each problem of `error` on one line: 'field.path: what is wrong (got value)'.

    `model` (the one validated) lets an unknown field list the accepted ones and drops the
    union tags pydantic puts into a location (`costmaps.forest.count` is `costmaps.count`).
    `flags`: the model was filled from command-line flags, so a field is named as its
    `--flag` (`max_time` is `--max-time`).
    """
    problems = error.errors()
    return [
        describe_problem(problem, model, flags) for problem in problems if not _follows_from_others(problem, problems)
    ]


def _follows_from_others(problem: Any, problems: Sequence[Any]) -> bool:
    """A list too short only because its failing items were dropped (pydantic reports both)."""
    where = tuple(problem["loc"])
    inside = (tuple(other["loc"][: len(where)]) == where and len(other["loc"]) > len(where) for other in problems)
    return problem["type"] == "too_short" and any(inside)


def describe_problem(problem: Any, model: type[BaseModel] | None = None, flags: bool = False) -> str:
    """One pydantic error (an entry of `ValidationError.errors()`) as one line."""
    path, annotation = written_path(problem["loc"], model)
    if flags and path:
        path = ["--" + path[0].replace("_", "-"), *path[1:]]
    where = ".".join(path) or "(top level)"
    kind = problem["type"]
    if kind == "missing":
        return f"{where}: required, but missing"
    if kind == "extra_forbidden":
        _, holder = written_path(problem["loc"][:-1], model)
        fields = sorted(holder.model_fields) if is_model(holder) else None
        accepted = f"; accepted: {fields}" if fields is not None else ""
        return f"{where}: unknown field{accepted} (got {_shown(problem['input'])})"
    if kind in ("union_tag_not_found", "union_tag_invalid"):
        tag = str(problem["ctx"]["discriminator"]).strip("'")
        tags = union_tags(annotation, tag) or str(problem["ctx"].get("expected_tags", "?"))
        if kind == "union_tag_not_found":
            return f"{where}.{tag}: required, one of {tags}"
        return f"{where}.{tag}: got {_shown(problem['ctx']['tag'])}, expected one of {tags}"
    message = str(problem["msg"]).removeprefix("Value error, ")
    given = problem.get("input")
    if isinstance(given, dict) or kind == YAML_BOOLEAN:
        return f"{where}: {message}"  # the message names the value itself (a model's check does)
    return f"{where}: {message} (got {_shown(given)})"


def written_path(location: Sequence[int | str], model: type[BaseModel] | None) -> tuple[list[str], Any]:
    """`location` as the user wrote it (without union tags) and the annotation found at its end."""
    path: list[str] = []
    annotation: Any = model
    for part in location:
        annotation = unwrapped(annotation)
        if union_members(annotation) is not None and isinstance(part, str):
            annotation = tagged_member(annotation, part)  # a tag pydantic inserted, not a field
            continue
        path.append(str(part))
        annotation = inner(annotation, part)
    return path, unwrapped(annotation)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN_INPUT_CHARS else text[: SHOWN_INPUT_CHARS - 3] + "..."
