"""The two distributions of this repository, built as pip builds them, in a copy of the sources
(this environment's setuptools, no index, nothing installed).

`orncbf` is the robot's install: the library alone, and numpy. `orncbf-stack` holds the
layers built on it (schemas, pipelines, services) and the `orncbf` command with the
quickstart's specs; every extra of orncbf but `client` and `mpc` brings it in, so that
`pip install orncbf[all]` has everything.
"""

from __future__ import annotations

import email
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import orncbf

ROOT = Path(__file__).resolve().parents[2]
LIBRARY = {"orncbf"}
STACK = {"schemas", "pipelines", "services", "orncbf_cli"}
SPECS = {"datagen.yaml", "train.yaml", "evaluate.yaml"}
ROBOT_EXTRAS = {"client", "mpc"}  # the extras that do not bring the stack in


def project(path: Path) -> dict:
    return tomllib.loads((path / "pyproject.toml").read_text())


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """{distribution: wheel}, built from a copy (setuptools writes build/ and egg-info into the tree)."""
    source = tmp_path_factory.mktemp("source")
    caches = shutil.ignore_patterns("__pycache__", "*.egg-info", "build")
    for name in (*LIBRARY, *STACK, "orncbf-stack"):
        shutil.copytree(ROOT / name, source / name, ignore=caches)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    out = tmp_path_factory.mktemp("wheels")
    for folder in (source, source / "orncbf-stack"):
        command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q"]
        built = subprocess.run([*command, "-w", str(out), str(folder)], capture_output=True, text=True, timeout=300)
        assert built.returncode == 0, built.stderr[-3000:]
    found = {path.name.split("-")[0]: path for path in out.glob("*.whl")}
    assert set(found) == {"orncbf", "orncbf_stack"}, found
    return found


def top_level(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as archive:
        return {name.split("/")[0] for name in archive.namelist() if ".dist-info/" not in name}


def metadata(wheel: Path, file: str) -> str:
    with zipfile.ZipFile(wheel) as archive:
        (path,) = [name for name in archive.namelist() if name.endswith(f".dist-info/{file}")]
        return archive.read(path).decode()


def test_the_robots_wheel_ships_the_library_alone_and_needs_numpy_alone(wheels: dict[str, Path]) -> None:
    assert top_level(wheels["orncbf"]) == LIBRARY
    requires = email.message_from_string(metadata(wheels["orncbf"], "METADATA")).get_all("Requires-Dist")
    assert [line for line in requires if "extra ==" not in line] == ["numpy>=1.26"]
    with zipfile.ZipFile(wheels["orncbf"]) as archive:  # no `orncbf` command without the layers it runs
        assert not [name for name in archive.namelist() if name.endswith("entry_points.txt")]


def test_the_stack_wheel_ships_the_layers_the_command_and_the_quickstart_specs(wheels: dict[str, Path]) -> None:
    assert top_level(wheels["orncbf_stack"]) == STACK
    with zipfile.ZipFile(wheels["orncbf_stack"]) as archive:
        shipped = {Path(name).name for name in archive.namelist() if name.startswith("orncbf_cli/quickstart_specs/")}
    assert shipped == SPECS
    assert "orncbf = orncbf_cli.main:main" in metadata(wheels["orncbf_stack"], "entry_points.txt")


def test_every_python_file_ships_in_exactly_one_wheel(wheels: dict[str, Path]) -> None:
    shipped: list[str] = []
    for wheel in wheels.values():
        with zipfile.ZipFile(wheel) as archive:
            shipped += [name for name in archive.namelist() if name.endswith(".py")]
    sources = sorted(
        path.relative_to(ROOT).as_posix()
        for layer in (*LIBRARY, *STACK)
        for path in (ROOT / layer).rglob("*.py")
        if "__pycache__" not in path.parts
    )
    assert sorted(shipped) == sources


SELF = re.compile(r"orncbf\[([\w,]+)\]")  # an extra that names others: "orncbf[pipeline,serve,mpc]"


def extra_requirements(extras: dict[str, list[str]], extra: str) -> set[str]:
    """The requirements an extra brings, through orncbf's extras that it names."""
    found: set[str] = set()
    for line in extras[extra]:
        if named := SELF.fullmatch(line):
            for inner in named[1].split(","):
                found |= extra_requirements(extras, inner)
        else:
            found.add(line)
    return found


def test_every_extra_but_the_robots_brings_the_stack_at_the_same_version() -> None:
    library, stack = project(ROOT), project(ROOT / "orncbf-stack")
    version = library["project"]["version"]
    assert stack["project"]["version"] == version == orncbf.__version__
    assert stack["project"]["dependencies"] == [f"orncbf[solve]=={version}"]
    extras = library["project"]["optional-dependencies"]
    for extra in extras:
        brings_stack = f"orncbf-stack=={version}" in extra_requirements(extras, extra)
        assert brings_stack == (extra not in ROBOT_EXTRAS), extra
    assert "orncbf" not in library["project"].get("scripts", {})  # the command is the stack's
    assert stack["project"]["scripts"] == {"orncbf": "orncbf_cli.main:main"}


# Run where no checkout is: the unpacked stack wheel first on sys.path, this repository off it.
OUTSIDE = """
import sys
sys.path.insert(0, sys.argv[1])
import orncbf_cli
from orncbf_cli.quickstart import specs_folder
assert orncbf_cli.__file__.startswith(sys.argv[1]), orncbf_cli.__file__
with specs_folder(None) as folder:
    print(" ".join(sorted(path.name for path in folder.iterdir() if path.is_file())))
"""


def test_an_installed_stack_finds_the_quickstart_specs_outside_a_checkout(wheels, tmp_path: Path) -> None:
    site = tmp_path / "site"
    with zipfile.ZipFile(wheels["orncbf_stack"]) as archive:
        archive.extractall(site)  # a pure-Python wheel's install is its files, unpacked
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    command = [sys.executable, "-c", OUTSIDE, str(site)]
    done = subprocess.run(command, cwd=tmp_path, env=environment, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert set(done.stdout.split()) == SPECS
