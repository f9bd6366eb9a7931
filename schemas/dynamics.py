"""The robot a spec names: a built-in dynamics or a user class by import path, with the
keyword arguments of its constructor (`orncbf.dynamics.make_dynamics` builds it).

The one dynamics spec of the job spec and the evaluation spec. Each has its own default
robot (the job spec: the Dubins car; the evaluation spec: the double integrator), filled in
by `with_default_robot` where a `dynamics` mapping leaves out its name.
"""

from __future__ import annotations

import re
from typing import Any

from pydantic import Field, field_validator

from schemas.base import StrictModel
from schemas.grid import PAPER_GRID_SHAPES

BUILTIN_DYNAMICS: tuple[str, ...] = tuple(PAPER_GRID_SHAPES)
IMPORT_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")


class DynamicsSpec(StrictModel):
    name: str = Field(description="dubins_car, double_integrator_2d, or a user class as 'package.module:Class'")
    parameters: dict[str, Any] = Field(
        default_factory=dict, description="constructor keyword arguments; the constructor checks them"
    )

    @field_validator("name")
    @classmethod
    def _known_or_import_path(cls, name: str) -> str:
        if name not in BUILTIN_DYNAMICS and not IMPORT_PATH.match(name):
            raise ValueError(f"must be one of {list(BUILTIN_DYNAMICS)} or an import path 'package.module:Class'")
        return name


def with_default_robot(dynamics: Any, name: str) -> Any:
    """A `dynamics` mapping with `name` filled in where it has none (anything else as it is)."""
    return {"name": name, **dynamics} if isinstance(dynamics, dict) and "name" not in dynamics else dynamics
