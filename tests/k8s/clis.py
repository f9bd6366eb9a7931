"""Command lines from manifests, the Dockerfile and the docs, parsed by the real `orncbf` parsers.

The parser is assembled as `orncbf_cli.main.main` assembles it: the top-level parser, one
subparser per entry of `SUBCOMMANDS`, and the chosen subcommand's own `add_arguments`.
Nothing is run.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io

from orncbf_cli.main import SUBCOMMANDS


def parse_cli(argv: list[str]) -> argparse.Namespace:
    """`orncbf ARGV...` parsed; an AssertionError with argparse's message if it is refused."""
    parser = argparse.ArgumentParser(prog="orncbf")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub = commands.add_parser(name, help=help_text)
        if argv and name == argv[0]:
            importlib.import_module(module_name).add_arguments(sub)
    errors = io.StringIO()
    try:
        with contextlib.redirect_stderr(errors):
            return parser.parse_args(argv)
    except SystemExit:
        raise AssertionError(f"orncbf {' '.join(argv)}: refused: {errors.getvalue().strip()}") from None
