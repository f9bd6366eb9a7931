"""The repository's imports, read from the source with `ast` (nothing is imported).

Every import statement counts, wherever it is: at module level, inside a function (a lazy
import), under `if TYPE_CHECKING:` (marked `type_only`). So does a string that is a module
path of the repository, which `importlib.import_module` or `python -m` would load.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ("orncbf", "schemas", "pipelines", "services", "orncbf_cli")
_MODULE_PATH = re.compile(r"(?:" + "|".join(LAYERS) + r")(?:\.\w+)*")


@dataclass(frozen=True)
class Import:
    source: str  # the importing module, e.g. "orncbf.training.run"
    target: str  # the imported module, as far as it is a module of this repository
    path: str  # the importing file, relative to the repository
    line: int
    type_only: bool = False  # under `if TYPE_CHECKING:`
    by_string: bool = False  # a module path in a string constant

    def __str__(self) -> str:
        how = " (a string)" if self.by_string else " (type hints only)" if self.type_only else ""
        return f"{self.path}:{self.line}: {self.source} -> {self.target}{how}"


@cache
def modules() -> dict[str, Path]:
    """{dotted name: file} of every module in the layers' folders."""
    found = {}
    for layer in LAYERS:
        for path in sorted((ROOT / layer).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def resolve(name: str) -> str:
    """The longest prefix of `name` that is a module here (`pkg.mod.func` -> `pkg.mod`), or `name`."""
    known = modules()
    candidate = name
    while candidate and candidate not in known:
        candidate = candidate.rpartition(".")[0]
    return candidate or name


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


class _Collector(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, path: str) -> None:
        self.module, self.path = module, path
        self.package = module if is_package else module.rpartition(".")[0]
        self.found: list[Import] = []
        self._type_only = 0

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test):
            self._type_only += 1
            for statement in node.body:
                self.visit(statement)
            self._type_only -= 1
            for statement in node.orelse:
                self.visit(statement)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:  # relative: from the package `level - 1` levels above this module's
            base = self.package.split(".")[: len(self.package.split(".")) - (node.level - 1)]
            stem = ".".join([*base, node.module] if node.module else base)
        else:
            stem = node.module or ""
        for alias in node.names:  # `from pkg import mod` imports the module pkg.mod
            self._add(f"{stem}.{alias.name}" if f"{stem}.{alias.name}" in modules() else stem, node.lineno)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str) and _MODULE_PATH.fullmatch(node.value):
            self.found.append(Import(self.module, node.value, self.path, node.lineno, by_string=True))

    def _add(self, name: str, line: int) -> None:
        target = resolve(name) if name.split(".")[0] in LAYERS else name
        self.found.append(Import(self.module, target, self.path, line, type_only=self._type_only > 0))


def imports_in(source: str, module: str, path: str, is_package: bool = False) -> list[Import]:
    """The imports of `source`, read as the module `module` (for relative imports) in `path`."""
    collector = _Collector(module, is_package, path)
    collector.visit(ast.parse(source, filename=path))
    return collector.found


@cache
def imports_of(module: str) -> tuple[Import, ...]:
    path = modules()[module]
    relative = path.relative_to(ROOT).as_posix()
    return tuple(imports_in(path.read_text(), module, relative, path.name == "__init__.py"))


def all_imports(layer: str) -> list[Import]:
    return [found for module in modules() if module.split(".")[0] == layer for found in imports_of(module)]


def cycles(edges: set[tuple[str, str]]) -> list[list[str]]:
    """The strongly connected components with more than one node (Tarjan), each sorted."""
    graph: dict[str, set[str]] = {}
    for source, target in edges:
        graph.setdefault(source, set()).add(target)
        graph.setdefault(target, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for neighbour in sorted(graph[node]):
            if neighbour not in index:
                connect(neighbour)
                low[node] = min(low[node], low[neighbour])
            elif neighbour in on_stack:
                low[node] = min(low[node], index[neighbour])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return sorted(found)
