"""Walking pydantic annotations: through `Annotated[...]`, optionals, tagged unions, models and
containers, to the annotation at a field path. The strict base (`schemas.base`) and the error
formatter (`schemas.problems`) both walk them."""

from __future__ import annotations

import types
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel


def unwrapped(annotation: Any) -> Any:
    """Without `Annotated[...]` and without `None` in an optional."""
    while True:
        if get_origin(annotation) is Annotated:
            annotation = get_args(annotation)[0]
            continue
        members = union_members(annotation)
        if members is not None and len(members) == 1:
            annotation = members[0]
            continue
        return annotation


def union_members(annotation: Any) -> list[Any] | None:
    if get_origin(annotation) in (Union, types.UnionType):
        return [member for member in get_args(annotation) if member is not type(None)]
    return None


def is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def tagged_member(annotation: Any, tag: str) -> Any:
    """The member of a union that `tag` names (its discriminator value or class name); None if none."""
    for member in union_members(annotation) or []:
        if is_model(member) and (
            member.__name__ == tag
            or any(
                get_origin(field.annotation) is Literal and tag in get_args(field.annotation)
                for field in member.model_fields.values()
            )
        ):
            return member
    return None


def inner(annotation: Any, part: int | str) -> Any:
    """The annotation of field, item or value `part` inside `annotation` (None where unknown)."""
    if is_model(annotation):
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


def union_tags(annotation: Any, discriminator: str) -> list[Any] | None:
    tags: list[Any] = []
    for member in union_members(annotation) or []:
        field = member.model_fields.get(discriminator) if is_model(member) else None
        if field is None or get_origin(field.annotation) is not Literal:
            return None
        tags.extend(get_args(field.annotation))
    return tags or None
