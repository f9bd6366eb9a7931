"""The library reads no environment variable: a setting that comes from the environment is
read at the edge (the command line, the server's `ServerSettings`) and handed to the library
as a parameter (the server's bearer token, the checkpoint cache directory). Checked on the
source, like the imports: `os.environ`, `os.getenv` and `from os import environ, getenv`."""

from __future__ import annotations

import ast

from tests.architecture.imports import ROOT, modules

READERS = {"environ", "getenv", "environb", "getenvb"}


def environment_reads(source: str) -> list[int]:
    """Lines of `source` that name the process environment through `os`."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and node.attr in READERS:
            if isinstance(node.value, ast.Name) and node.value.id == "os":
                found.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module == "os":
            if any(alias.name in READERS for alias in node.names):
                found.append(node.lineno)
    return found


def test_the_library_reads_no_environment_variable():
    reads = [
        f"{path.relative_to(ROOT)}:{line}"
        for name, path in modules().items()
        if name.split(".")[0] == "orncbf"
        for line in environment_reads(path.read_text())
    ]
    assert not reads, "read these at the edge and pass them in:\n" + "\n".join(reads)


def test_the_scan_sees_every_spelling():
    source = (
        'import os\nfrom os import getenv\na = os.environ["X"]\nb = os.getenv("Y")\n"""os.environ in a docstring"""\n'
    )
    assert environment_reads(source) == [2, 3, 4]
