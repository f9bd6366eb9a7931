"""Layers point one way, checked on the source (tests/architecture/imports.py: every import
statement, lazy and type-only ones included, and module paths in strings).

Bottom to top:

    orncbf       the library; its robot-side modules need numpy alone
    schemas      the pydantic contracts; they may name the library's constants (payload format)
    pipelines    Ray programs      } peers: neither imports the other
    services     the model server  }
    orncbf_cli   the `orncbf` command, which assembles the commands of every layer

A module may import its own layer and the layers below it, never one above, in any form.
One upward edge is part of the design: the library names schemas' classes in type hints,
under `if TYPE_CHECKING:`, and reads the spec objects it is given by attribute, so nothing
of it imports schemas when it runs; only its own commands (`orncbf.cli`), which parse a
user's files at the edge, import schemas at run time.

Within the library, no import cycle: neither between its top-level modules and packages
nor between its modules.

KNOWN_* entries are edges found here that another part of issue 14 removes; each names
the part. An entry that no longer matches fails too, so that it is deleted with the edge.
"""

from __future__ import annotations

import sys

from tests.architecture.imports import LAYERS, Import, all_imports, cycles, imports_in, modules

RANK = {"orncbf": 0, "schemas": 1, "pipelines": 2, "services": 2, "orncbf_cli": 3}
ROBOT_SIDE = ("orncbf.runtime", "orncbf.dynamics", "orncbf.interpolation", "orncbf.client")
ROBOT_THIRD_PARTY = {"numpy", "httpx"}  # httpx: orncbf.client alone (`orncbf[client]`)

# (importing module, imported module) -> why it is still here
KNOWN_UPWARD: dict[tuple[str, str], str] = {}
KNOWN_CYCLE_EDGES: dict[tuple[str, str], str] = {}


def layer_of(module: str) -> str:
    return module.split(".")[0]


def allowed(found: Import) -> bool:
    source, target = layer_of(found.source), layer_of(found.target)
    if target not in LAYERS or source == target:
        return True
    if RANK[target] < RANK[source]:
        return True
    if (source, target) == ("orncbf", "schemas") and not found.by_string:
        return found.type_only or found.source.startswith("orncbf.cli.") or found.source == "orncbf.cli"
    return False


def upward(layer: str) -> list[Import]:
    return [found for found in all_imports(layer) if not allowed(found)]


def unknown(found: list[Import]) -> list[str]:
    return [str(f) for f in found if (f.source, f.target) not in KNOWN_UPWARD]


def test_the_library_never_reaches_up_to_the_pipelines_the_services_or_the_command_line():
    above = {"pipelines", "services", "orncbf_cli"}
    reaching = [f for f in all_imports("orncbf") if layer_of(f.target) in above]
    assert not reaching, "\n".join(map(str, reaching))


def test_no_layer_imports_one_above_it_or_a_peer():
    found = [f for layer in LAYERS for f in upward(layer)]
    assert not unknown(found), "\n".join(unknown(found))


def test_the_known_upward_edges_are_still_there():
    present = {(f.source, f.target) for layer in LAYERS for f in upward(layer)}
    stale = {edge: why for edge, why in KNOWN_UPWARD.items() if edge not in present}
    assert not stale, f"remove these from KNOWN_UPWARD, they are gone: {stale}"


def library_edges() -> dict[tuple[str, str], list[Import]]:
    """orncbf module -> orncbf module, without a module's imports of its own package
    (`orncbf.training.run` importing `orncbf.training` is the package importing its parts)."""
    edges: dict[tuple[str, str], list[Import]] = {}
    for found in all_imports("orncbf"):
        if layer_of(found.target) != "orncbf" or found.by_string or found.target not in modules():
            continue
        if found.source == found.target or found.source.startswith(found.target + "."):
            continue
        edges.setdefault((found.source, found.target), []).append(found)
    return edges


def top_level(module: str) -> str:
    """`orncbf.training.run` -> `orncbf.training`; the root package stays itself."""
    return ".".join(module.split(".")[:2])


def test_the_library_has_no_import_cycle_between_its_modules():
    edges = {edge for edge in library_edges() if edge not in KNOWN_CYCLE_EDGES}
    found = cycles(edges)
    assert not found, "\n".join(" <-> ".join(cycle) for cycle in found)


def test_the_library_has_no_import_cycle_between_its_top_level_modules_and_packages():
    edges = {
        (top_level(source), top_level(target))
        for source, target in library_edges()
        if (source, target) not in KNOWN_CYCLE_EDGES and top_level(source) != top_level(target)
    }
    found = cycles(edges)
    assert not found, "\n".join(" <-> ".join(cycle) for cycle in found)


def test_the_known_cycle_edges_are_still_there():
    stale = {edge: why for edge, why in KNOWN_CYCLE_EDGES.items() if edge not in library_edges()}
    assert not stale, f"remove these from KNOWN_CYCLE_EDGES, they are gone: {stale}"


def robot_side(module: str) -> bool:
    return module == "orncbf" or any(module == m or module.startswith(m + ".") for m in ROBOT_SIDE)


def test_the_robot_side_imports_the_standard_library_numpy_and_itself_alone():
    outside = []
    for found in all_imports("orncbf"):
        if not robot_side(found.source) or found.by_string:
            continue
        top = found.target.split(".")[0]
        third_party = top not in sys.stdlib_module_names and top != "orncbf"
        if (top == "orncbf" and not robot_side(found.target)) or (third_party and top not in ROBOT_THIRD_PARTY):
            outside.append(str(found))
        elif top == "httpx" and found.source != "orncbf.client":
            outside.append(str(found))
    assert not outside, "\n".join(outside)


# What a violation looks like to the scanner: read as if it were orncbf/training/example.py.
SNIPPET = """
import importlib
from typing import TYPE_CHECKING

from ..grid import StateGrid
from orncbf import sdf

if TYPE_CHECKING:
    from schemas.train import TrainSpec


def later():
    from pipelines.datagen import cli
    from schemas.serving import ModelInfo

    return importlib.import_module("services.model_server.cli")
"""


def test_the_scan_sees_relative_lazy_type_only_and_string_imports():
    found = imports_in(SNIPPET, "orncbf.training.example", "orncbf/training/example.py")
    seen = {(f.target, f.type_only, f.by_string): allowed(f) for f in found if layer_of(f.target) in LAYERS}
    assert seen == {
        ("orncbf.grid", False, False): True,
        ("orncbf.sdf", False, False): True,
        ("schemas.train", True, False): True,  # a type hint
        ("pipelines.datagen.cli", False, False): False,  # lazy
        ("schemas.serving", False, False): False,  # lazy, at run time
        ("services.model_server.cli", False, True): False,  # importlib, by string
    }
