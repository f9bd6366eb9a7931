"""The strict base every spec model derives from: frozen, no unknown fields, and no boolean
where the field is not a boolean.

YAML 1.1 (what `yaml.safe_load` reads, and most YAML tools) reads a bare on, yes or true
as true and off, no or false as false. The files are read that way (`schemas.spec_file`),
so a spec means what other tools read in it; instead, `StrictModel` refuses a boolean in
any field that is not a boolean (`variant: on`, `count: yes`, `calibration: no`) with a
hint to quote it.
"""

from __future__ import annotations

import types
from typing import Annotated, Any, Literal, Self, Union, get_args, get_origin

from pydantic import BaseModel, ConfigDict, ModelWrapValidatorHandler, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError
from pydantic_core.core_schema import ErrorType

from schemas.annotations import inner, is_model, union_members, unwrapped

YAML_BOOLEAN = "yaml_boolean"  # the error type of a boolean in a field that is not one
KNOWN_ERROR_TYPES = frozenset(get_args(ErrorType))
TYPE_WORDS: dict[Any, str] = {
    str: "a string", int: "an integer", float: "a number", list: "a list", tuple: "a list", dict: "a mapping",
}  # fmt: skip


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


# --- booleans from YAML ------------------------------------------------------------------


def _admits_boolean(annotation: Any) -> bool:
    annotation = unwrapped(annotation)
    if annotation is bool or annotation is Any or annotation is object:
        return True
    if get_origin(annotation) is Literal:
        return any(isinstance(value, bool) for value in get_args(annotation))
    members = union_members(annotation)
    return members is not None and any(_admits_boolean(member) for member in members)


def _stray_boolean(value: Any, annotation: Any) -> tuple[str, bool, Any] | None:
    """(where inside the value, the boolean, what was expected there) of a boolean the
    annotation does not admit; None where there is none."""
    if isinstance(value, bool):
        return None if _admits_boolean(annotation) else ("", value, annotation)
    annotation = unwrapped(annotation)
    if _admits_boolean(annotation) or union_members(annotation) is not None:
        return None  # a union's members are checked by their own models
    origin = get_origin(annotation)
    if isinstance(value, list | tuple) and origin in (list, tuple, set, frozenset):
        for index, item in enumerate(value):
            found = _stray_boolean(item, inner(annotation, index))
            if found is not None:
                return (f"item {index}", *found[1:]) if not found[0] else found
    if isinstance(value, dict) and origin is dict:
        for key, item in value.items():
            found = _stray_boolean(item, inner(annotation, key))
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
    if is_model(annotation):
        return "a mapping of fields"
    kind = get_origin(annotation) or annotation
    return TYPE_WORDS[kind] if kind in TYPE_WORDS else str(getattr(annotation, "__name__", annotation))


def _boolean_message(field: str, where: str, boolean: bool, expected: Any) -> str:
    spelled = "on as true, like yes and true" if boolean else "off as false, like no and false"
    named = unwrapped(expected)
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
