"""`orncbf` entry point (the console script): one parser over the commands of every layer.

Each command is a module with `add_arguments(parser)` and `run(args) -> int`: the library's
in `orncbf.cli`, the pipelines' and the model server's beside their code, the quickstart
here. A module is imported only when its command is chosen, so `orncbf solve` never
imports Ray or FastAPI and `orncbf serve` never imports JAX.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from orncbf.redaction import redact

# subcommand -> (module with `add_arguments(parser)` and `run(args) -> int`, help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "solve": ("orncbf.cli.solve", "solve HJ reachability for one occupancy grid"),
    "quickstart": ("orncbf_cli.quickstart", "run the main job end to end on the embedded default"),
    "datagen": ("pipelines.datagen.cli", "generate a dataset on Ray: run, status, submit, check"),
    "train": ("pipelines.training.cli", "train an ORN-CBF/ON-CBF model from a dataset store"),
    "calibrate": ("orncbf.cli.calibrate", "choose a checkpoint's safety margin δ with a false-safe certificate"),
    "plot": ("orncbf.cli.plot", "plot a checkpoint's h against the HJ target, and its training curves"),
    "serve": ("services.model_server.cli", "serve a checkpoint over HTTP: occupancy grids in, main networks out"),
    "checkpoints": ("orncbf.cli.checkpoints", "download and verify checkpoints (pull)"),
    "evaluate": ("pipelines.evaluation.cli", "closed-loop evaluation of safety filters in simulated scenarios"),
    "margin-sweep": ("pipelines.evaluation.margin_sweep", "the same scenarios once per margin δ: safety against δ"),
    "diagnose": ("pipelines.evaluation.diagnose", "why each collision of a run happened, against the HJ oracle"),
    "tune-ecbf": ("pipelines.evaluation.tune", "grid search of the ECBF gains K = [k0, k1] on one scenario set"),
    "density-sweep": ("pipelines.evaluation.density", "collision and success rates against the number of obstacles"),
}


class UsageError(Exception):
    """A user mistake: printed as one line, exit code 2."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="orncbf", description="Learned safety filters from occupancy grids.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = argv[0] if argv and argv[0] in SUBCOMMANDS else None
    modules = {}
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=help_text, description=help_text)
        if name == chosen:  # only the chosen subcommand's module is imported
            modules[name] = importlib.import_module(module_name)
            modules[name].add_arguments(sub)
    args = parser.parse_args(argv)
    module = modules.get(args.command) or importlib.import_module(SUBCOMMANDS[args.command][0])
    try:
        return int(module.run(args) or 0)
    except (UsageError, ValueError, FileNotFoundError) as error:
        print(f"orncbf {args.command}: error: {redact(str(error))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"orncbf {args.command}: interrupted", file=sys.stderr)
        return 130
