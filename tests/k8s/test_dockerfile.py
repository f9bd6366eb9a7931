"""docker/Dockerfile, read statically: no Docker engine runs here, so the image is not built
in the tests. What can be checked without building is: pinned base, non-root user, the
server's port and command, COPY sources that exist and pass .dockerignore, installs through
constraints.txt with the CPU build of torch (its index a build argument, a wheel directory an
optional build context), the extras each target installs, and the commands
scripts/build-images.sh runs."""

from __future__ import annotations

import re
import subprocess
import tomllib

import pytest

from services.model_server.settings import ServerSettings
from tests.k8s.clis import parse_cli
from tests.k8s.deployments import ROOT
from tests.k8s.dockerfile import Stage, copies, ignore_patterns, ignored, parse, run_commands

DOCKERFILE = ROOT / "docker" / "Dockerfile"
TARGETS = {"server": "serve", "worker": "pipeline"}  # target -> the orncbf extra it installs
UID = "10001"
TORCH_INDEX = "https://download.pytorch.org/whl/cpu"
PINNED_PYTHON = re.compile(r"python:3\.11\.\d+-slim(-[a-z]+)?(@sha256:[0-9a-f]{64})?")


@pytest.fixture(scope="module")
def stages() -> dict[str, Stage]:
    return parse(DOCKERFILE)


def tracked_files() -> list[str]:
    listing = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return listing.stdout.split()


def arg_defaults(stage: Stage) -> dict[str, str]:
    """The defaults of the ARGs declared in the stage's chain (a later one wins)."""
    defaults = {}
    for instruction in stage.all("ARG"):
        name, has_default, default = instruction.arguments.strip().partition("=")
        if has_default:
            defaults[name] = default.strip('"')
    return defaults


def venv_build(stages: dict[str, Stage], target: str) -> Stage:
    """The stage that builds the virtual environment the target copies in."""
    (source,) = [c.from_stage for c in copies(stages[target]) if c.from_stage and c.sources == ["/opt/venv"]]
    assert source is not None
    return stages[source]


def test_targets_exist(stages: dict[str, Stage]) -> None:
    assert set(TARGETS) <= set(stages)


@pytest.mark.parametrize("target", TARGETS)
def test_base_image_is_a_pinned_python_3_11_slim(stages: dict[str, Stage], target: str) -> None:
    base = stages[target].external_base()
    assert PINNED_PYTHON.fullmatch(base), f"{target} starts from {base!r}: expected python:3.11.<patch>-slim..."
    for stage in stages.values():  # every image pulled from a registry is pinned alike
        empty = stage.base == "scratch" and not stage.instructions  # nothing pulled, nothing in it
        assert stage.base in stages or PINNED_PYTHON.fullmatch(stage.base) or empty, stage.base


@pytest.mark.parametrize("target", TARGETS)
def test_runs_as_the_non_root_uid(stages: dict[str, Stage], target: str) -> None:
    user = stages[target].effective_user()
    assert user is not None and user.split(":")[0] == UID, f"{target}: USER {user!r}"
    # The uid is created in the image (a name-less uid works, but HOME and ownership need it).
    assert any(f"--uid {UID}" in command for command in run_commands(stages[target]))


def test_server_port_and_environment_are_the_settings_defaults(stages: dict[str, Stage]) -> None:
    server = stages["server"]
    default_port = ServerSettings.model_fields["port"].default
    assert server.exposed_ports() == {default_port}
    env = server.effective_env()
    orncbf_env = {k: v for k, v in env.items() if k.startswith("ORNCBF_")}
    assert int(orncbf_env["ORNCBF_PORT"]) == default_port
    assert orncbf_env["ORNCBF_HOST"] == "0.0.0.0"  # reachable from outside the container
    # Every ORNCBF_ variable is a settings field, and its value validates.
    fields = {k.removeprefix("ORNCBF_").lower(): v for k, v in orncbf_env.items()}
    assert set(fields) <= set(ServerSettings.model_fields)
    # as pydantic-settings reads them from the environment, with the token `docker run -e` (or the
    # k8s Secret) must add: the image listens on 0.0.0.0, where a server without one refuses to start
    ServerSettings.model_validate({**fields, "auth_token": "a token given at run time"})


def test_server_command_is_orncbf_serve(stages: dict[str, Stage]) -> None:
    command = stages["server"].effective_command()
    assert command[:2] == ["orncbf", "serve"]
    parse_cli(command[1:])  # the real `orncbf serve` parser accepts the arguments


def test_worker_leaves_the_command_to_kuberay(stages: dict[str, Stage]) -> None:
    # KubeRay sets every Ray container's command; an ENTRYPOINT would be in the way of
    # `docker run orncbf-worker orncbf ...` and of shells KubeRay starts.
    worker = stages["worker"]
    assert not worker.all("ENTRYPOINT")
    assert "/opt/venv/bin" in worker.effective_env()["PATH"].split(":")
    # KubeRay's `bash -lc` resets PATH from /etc/profile: profile.d puts the venv back.
    assert any("/etc/profile.d/" in c and "/opt/venv/bin" in c for c in run_commands(worker))
    assert any("wget" in c and "apt-get install" in c for c in run_commands(worker))  # KubeRay's probes


@pytest.mark.parametrize("target", TARGETS)
def test_installs_go_through_constraints_and_the_cpu_torch(stages: dict[str, Stage], target: str) -> None:
    commands = [c for c in run_commands(venv_build(stages, target)) if "pip install" in c]
    assert commands, target
    for command in commands:
        assert re.search(r"(-c|--constraint)[ =]constraints\.txt", command), command
    torch_install, *project_installs = commands
    assert torch_install.split()[-1] == "torch"
    # The index is a build argument whose default is the CPU index.
    assert re.search(r'--index-url "?\$\{?TORCH_INDEX_URL\}?"?(\s|$)', torch_install), torch_install
    assert arg_defaults(venv_build(stages, target))["TORCH_INDEX_URL"] == TORCH_INDEX
    extras = {m for c in project_installs for m in re.findall(r'"\.\[([\w,]+)\]"', c)}
    assert extras == {TARGETS[target]}, f"{target} installs orncbf[{extras}]"
    optional = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert TARGETS[target] in optional
    assert "torch==2.13.0" in (ROOT / "constraints.txt").read_text().split()


def test_torch_wheels_are_empty_unless_a_build_context_replaces_them(stages: dict[str, Stage]) -> None:
    # `--build-context torch-wheels=DIR` replaces the stage; by default the torch install
    # searches an empty directory, so only the index counts.
    wheels = stages["torch-wheels"]
    assert wheels.base == "scratch" and not wheels.instructions
    for target in TARGETS:
        torch_install = next(c for c in run_commands(venv_build(stages, target)) if "pip install" in c)
        mount = re.search(r"--mount=type=bind,from=torch-wheels,target=(\S+)", torch_install)
        assert mount and f"--find-links {mount[1]}" in torch_install, torch_install


def test_build_script_builds_both_targets_under_the_manifests_names() -> None:
    # scripts/build-images.sh with `echo` as the engine prints the build commands it runs.
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    env = {"PATH": "/usr/bin:/bin", "CONTAINER_ENGINE": "echo", "BUILD_FLAGS": "--network host",
           "PYTHON_IMAGE": "localhost/python-standin:3.11", "TORCH_INDEX_URL": "https://pypi.org/simple",
           "TORCH_WHEELS": str(ROOT / "docker")}  # fmt: skip
    script = ROOT / "scripts" / "build-images.sh"
    run = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, check=True)
    builds = [line.split() for line in run.stdout.splitlines() if line.startswith("build ")]
    assert [(b[b.index("--target") + 1], b[b.index("-t") + 1]) for b in builds] == [
        (target, f"orncbf-{target}:{version}") for target in TARGETS
    ]
    for words in builds:
        assert words[words.index("-f") + 1] == "docker/Dockerfile" and words[-1] == "."
        assert {"PYTHON_IMAGE=localhost/python-standin:3.11", "TORCH_INDEX_URL=https://pypi.org/simple"} <= set(
            words[i + 1] for i, w in enumerate(words) if w == "--build-arg"
        )
        assert f"torch-wheels={ROOT / 'docker'}" in words and "--network" in words
    bare = subprocess.run(["bash", str(script), "worker"], env={"PATH": "/usr/bin:/bin", "CONTAINER_ENGINE": "echo"},
                          capture_output=True, text=True, check=True)  # fmt: skip
    (build,) = [line.split() for line in bare.stdout.splitlines() if line.startswith("build ")]
    assert "--build-arg" not in build and "--build-context" not in build  # the Dockerfile's defaults


def test_constraints_are_copied_before_the_first_install(stages: dict[str, Stage]) -> None:
    for target in TARGETS:
        seen_constraints = False
        for stage in venv_build(stages, target).chain():
            for instruction in stage.instructions:
                if instruction.keyword == "COPY" and "constraints.txt" in instruction.arguments.split():
                    seen_constraints = True
                if instruction.keyword == "RUN" and "pip install" in instruction.arguments:
                    assert seen_constraints, f"{target}: pip install before constraints.txt is copied"


def test_copied_sources_exist_and_pass_dockerignore(stages: dict[str, Stage]) -> None:
    patterns = ignore_patterns(ROOT / ".dockerignore")
    tracked = tracked_files()
    names = list(stages)
    for index, stage in enumerate(stages.values()):
        for copy in copies(stage):
            if copy.from_stage is not None:
                assert copy.from_stage in names[:index], f"COPY --from={copy.from_stage}: no earlier stage"
                continue
            for source in copy.sources:
                assert (ROOT / source).exists(), f"COPY {source}: not in the repository"
                inside = [f for f in tracked if f == source or f.startswith(source.rstrip("/") + "/")]
                assert inside, f"COPY {source}: no tracked file"
                left_out = [f for f in inside if ignored(f, patterns) and "__pycache__" not in f]
                assert not left_out, f".dockerignore leaves out {left_out[:3]} that COPY {source} needs"


def test_dockerignore_keeps_local_state_out() -> None:
    patterns = ignore_patterns(ROOT / ".dockerignore")
    left_out = [
        ".venv/bin/python", ".venv-test/x", ".git/HEAD", "runs/a/best", "artifacts/checkpoints/index.json",
        "orncbf/__pycache__/grid.cpython-311.pyc", "orncbf.egg-info/PKG-INFO", "tests/k8s/test_dockerfile.py",
    ]  # fmt: skip
    for path in left_out:
        assert ignored(path, patterns), path
    for path in ("pyproject.toml", "orncbf/grid.py", "services/model_server/main.py", "specs/dubins_tiny.yaml"):
        assert not ignored(path, patterns), path


def test_the_package_needs_only_what_is_copied(stages: dict[str, Stage]) -> None:
    # setuptools builds orncbf and orncbf-stack from these: the packages each pyproject
    # includes (their top-level folders), both pyprojects, and orncbf's readme.
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    stack = tomllib.loads((ROOT / "orncbf-stack" / "pyproject.toml").read_text())
    packages = {
        pattern.split(".")[0].rstrip("*")
        for pyproject in (project, stack)
        for pattern in pyproject["tool"]["setuptools"]["packages"]["find"]["include"]
    }
    copied = {source for c in copies(stages["builder"]) if c.from_stage is None for source in c.sources}
    needed = {"pyproject.toml", "orncbf-stack/pyproject.toml", project["project"]["readme"], "constraints.txt"}
    assert packages | needed <= copied


def test_every_image_installs_the_stack_beside_orncbf(stages: dict[str, Stage]) -> None:
    # orncbf's extras need orncbf-stack, which no index has: it is installed from its folder.
    for target in TARGETS:
        project_installs = [c for c in run_commands(venv_build(stages, target)) if "pip install" in c][1:]
        assert any("./orncbf-stack" in command.split() for command in project_installs), target
