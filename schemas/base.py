"""What every spec shares: the strict base model, the spec-file reader and the error formatter.

A spec is read once, at the edge: `read_spec_file` turns a .yaml/.yml/.json file into a
mapping, `validate_spec` turns a mapping into a model or a `SpecError` that lists every
problem, one line each, naming the field path, what is wrong and what is accepted.

YAML 1.1 (what `yaml.safe_load` reads, and most YAML tools) reads a bare on, yes or true
as true and off, no or false as false. The files are read that way, so a spec means what
other tools read in it; instead, `StrictModel` refuses a boolean in any field that is not
a boolean (`variant: on`, `count: yes`, `calibration: no`) with a hint to quote it.
"""

from __future__ import annotations

import json
import types
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal, Self, TypeVar, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ConfigDict, ModelWrapValidatorHandler, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError
from pydantic_core.core_schema import ErrorType

SPEC_SUFFIXES = (".yaml", ".yml", ".json")
SHOWN_INPUT_CHARS = 120  # a value longer than this is cut in a message
YAML_BOOLEAN = "yaml_boolean"  # the error type of a boolean in a field that is not one
KNOWN_ERROR_TYPES = frozenset(get_args(ErrorType))
TYPE_WORDS: dict[Any, str] = {
    str: "a string", int: "an integer", float: "a number", list: "a list", tuple: "a list", dict: "a mapping",
}  # fmt: skip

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


class StrictModel(BaseModel):
    """Frozen, no unknown fields, and no boolean where the field is not a boolean."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # A model validator, not a field validator: a union's tag field may carry no validator.
    @model_validator(mode="wrap")
    @classmethod
    def _no_stray_boolean(cls, data: Any, handler: ModelWrapValidatorHandler[Self]) -> Self:
        strays: list[InitErrorDetails] = []
        for name, value in data.items() if isinstance(data, dict) else ():
            field = cls.model_fields.get(name) if isinstance(name, str) else None
            stray = _stray_boolean(value, field.annotation) if field is not None else None
            if stray is not None:
                message = _boolean_message(name, *stray)
                strays.append(
                    InitErrorDetails(type=PydanticCustomError(YAML_BOOLEAN, message), loc=(name,), input=value)
                )
        if not strays:
            return handler(data)
        try:  # the other problems are reported too
            handler(data)
        except ValidationError as others:
            stray_fields = {stray["loc"] for stray in strays}
            strays += [_again(error) for error in others.errors() if tuple(error["loc"][:1]) not in stray_fields]
        order = {name: index for index, name in enumerate(cls.model_fields)}  # pydantic's order: the fields'
        strays.sort(key=lambda error: order.get(str(error["loc"][0]), len(order)) if error["loc"] else -1)
        raise ValidationError.from_exception_data(cls.__name__, strays)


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
        fields = sorted(holder.model_fields) if _is_model(holder) else None
        accepted = f"; accepted: {fields}" if fields is not None else ""
        return f"{where}: unknown field{accepted} (got {_shown(problem['input'])})"
    if kind in ("union_tag_not_found", "union_tag_invalid"):
        tag = str(problem["ctx"]["discriminator"]).strip("'")
        tags = _union_tags(annotation, tag) or str(problem["ctx"].get("expected_tags", "?"))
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
        annotation = _unwrapped(annotation)
        if _union_members(annotation) is not None and isinstance(part, str):
            annotation = _tagged_member(annotation, part)  # a tag pydantic inserted, not a field
            continue
        path.append(str(part))
        annotation = _inner(annotation, part)
    return path, _unwrapped(annotation)


# --- walking annotations ---------------------------------------------------------------


def _unwrapped(annotation: Any) -> Any:
    """Without `Annotated[...]` and without `None` in an optional."""
    while True:
        if get_origin(annotation) is Annotated:
            annotation = get_args(annotation)[0]
            continue
        members = _union_members(annotation)
        if members is not None and len(members) == 1:
            annotation = members[0]
            continue
        return annotation


def _union_members(annotation: Any) -> list[Any] | None:
    if get_origin(annotation) in (Union, types.UnionType):
        return [member for member in get_args(annotation) if member is not type(None)]
    return None


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _tagged_member(annotation: Any, tag: str) -> Any:
    """The member of a union that `tag` names (its discriminator value or class name); None if none."""
    for member in _union_members(annotation) or []:
        if _is_model(member) and (
            member.__name__ == tag
            or any(
                get_origin(field.annotation) is Literal and tag in get_args(field.annotation)
                for field in member.model_fields.values()
            )
        ):
            return member
    return None


def _inner(annotation: Any, part: int | str) -> Any:
    """The annotation of field, item or value `part` inside `annotation` (None where unknown)."""
    if _is_model(annotation):
        field = annotation.model_fields.get(str(part))
        return field.annotation if field is not None else None
    origin, args = get_origin(annotation), get_args(annotation)
    if origin in (list, set, frozenset) and args:
        return args[0]
    if origin is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[part] if isinstance(part, int) and part < len(args) else None
    if origin is dict and len(args) == 2:
        return args[1]
    return None


def _union_tags(annotation: Any, discriminator: str) -> list[Any] | None:
    tags: list[Any] = []
    for member in _union_members(annotation) or []:
        field = member.model_fields.get(discriminator) if _is_model(member) else None
        if field is None or get_origin(field.annotation) is not Literal:
            return None
        tags.extend(get_args(field.annotation))
    return tags or None


# --- booleans from YAML ------------------------------------------------------------------


def _admits_boolean(annotation: Any) -> bool:
    annotation = _unwrapped(annotation)
    if annotation is bool or annotation is Any or annotation is object:
        return True
    if get_origin(annotation) is Literal:
        return any(isinstance(value, bool) for value in get_args(annotation))
    members = _union_members(annotation)
    return members is not None and any(_admits_boolean(member) for member in members)


def _stray_boolean(value: Any, annotation: Any) -> tuple[str, bool, Any] | None:
    """(where inside the value, the boolean, what was expected there) of a boolean the
    annotation does not admit; None where there is none."""
    if isinstance(value, bool):
        return None if _admits_boolean(annotation) else ("", value, annotation)
    annotation = _unwrapped(annotation)
    if _admits_boolean(annotation) or _union_members(annotation) is not None:
        return None  # a union's members are checked by their own models
    origin = get_origin(annotation)
    if isinstance(value, list | tuple) and origin in (list, tuple, set, frozenset):
        for index, item in enumerate(value):
            found = _stray_boolean(item, _inner(annotation, index))
            if found is not None:
                return (f"item {index}", *found[1:]) if not found[0] else found
    if isinstance(value, dict) and origin is dict:
        for key, item in value.items():
            found = _stray_boolean(item, _inner(annotation, key))
            if found is not None:
                return (f"key {key!r}", *found[1:]) if not found[0] else found
    return None


def _accepted(annotation: Any) -> str:
    """What a field of this annotation accepts, in words."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    if annotation is type(None):
        return "null"
    if get_origin(annotation) is Literal:
        values = [repr(value) for value in get_args(annotation)]
        return values[0] if len(values) == 1 else f"{', '.join(values[:-1])} or {values[-1]}"
    if get_origin(annotation) in (Union, types.UnionType):
        alternatives = dict.fromkeys(_accepted(member) for member in get_args(annotation))  # once each, in order
        return " or ".join(alternatives)
    if _is_model(annotation):
        return "a mapping of fields"
    kind = get_origin(annotation) or annotation
    return TYPE_WORDS[kind] if kind in TYPE_WORDS else str(getattr(annotation, "__name__", annotation))


def _boolean_message(field: str, where: str, boolean: bool, expected: Any) -> str:
    spelled = "on as true, like yes and true" if boolean else "off as false, like no and false"
    named = _unwrapped(expected)
    literals = get_args(named) if get_origin(named) is Literal else ()
    hint = ""
    if named is str or (literals and all(isinstance(value, str) for value in literals)):
        spellings = ("on", "yes", "true", "y") if boolean else ("off", "no", "false", "n")
        word = next((v for v in literals if v.lower() in spellings), "on" if boolean else "off")
        hint = f': quote it, e.g. {field}: "{word}"' if not where else f': quote it, e.g. "{word}"'
    inside = f"{where} " if where else ""
    return f"{inside}must be {_accepted(expected)}, got the boolean {boolean} (YAML reads a bare {spelled}{hint})"


def _again(error: Any) -> InitErrorDetails:
    """A reported pydantic error as one to raise once more (custom types keep their message)."""
    kind = error["type"]
    if kind in KNOWN_ERROR_TYPES:
        details = InitErrorDetails(type=kind, loc=error["loc"], input=error["input"])
        if "ctx" in error:
            details["ctx"] = error["ctx"]
        return details
    return InitErrorDetails(type=PydanticCustomError(kind, error["msg"]), loc=error["loc"], input=error["input"])


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN_INPUT_CHARS else text[: SHOWN_INPUT_CHARS - 3] + "..."
