"""What `orncbf tune-ecbf` and `orncbf density-sweep` share: the observation size of the
hand-designed filters (spec sensor, `--cells`/`--resolution`, or a checkpoint's observation),
where the runs go (Ray or in-process), and comma-separated lists on the command line."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from schemas.evaluation import EvaluationSpec, parse_evaluation_spec

Number = TypeVar("Number", int, float)


def parse_list(option: str, text: str, kind: Callable[[str], Number], example: str) -> list[Number]:
    """`--option a,b,c` as numbers of `kind`; a one-line error naming the option otherwise."""
    try:
        values = [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"{option} {text!r}: give comma-separated numbers, e.g. {example}") from None
    if not values:
        raise ValueError(f"{option} {text!r} names no value; e.g. {example}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--checkpoint", action="append", default=[], metavar="URI",
                        help="a checkpoint: its learned filter, and its observation size for the others")  # fmt: skip
    parser.add_argument("--cells", type=int, help="observation cells per side (overrides the spec's sensor.cells)")
    parser.add_argument("--resolution", type=float, help="observation m/cell (overrides the spec's sensor.resolution)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--workers", type=int, help="Ray actors (default: one per CPU of the cluster)")
    parser.add_argument("--address", help="join this Ray cluster; default: start a local one")
    parser.add_argument("--in-process", action="store_true", help="no Ray: run every scenario in this process")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def resolved(spec: EvaluationSpec, args: argparse.Namespace, filters: Sequence[str]) -> tuple[EvaluationSpec, Any]:
    """(spec, {variant: LearnedSource}): the spec's sensor with --cells/--resolution, else the first
    checkpoint's observation, written in, so that every run of a sweep sees one observation size;
    every filter is checked to fit before anything runs."""
    from orncbf.dynamics import make_dynamics
    from orncbf.evaluation.filters import validate_filters
    from orncbf.evaluation.runner import describe_source, sensor_for
    from pipelines.evaluation.cli import learned_sources

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    sources = learned_sources(argparse.Namespace(checkpoint=args.checkpoint, server=[]))
    models = {name: describe_source(source) for name, source in sources.items()}
    data = spec.model_dump(mode="json")
    sensor = data["sensor"]
    for option, field in ((args.cells, "cells"), (args.resolution, "resolution")):
        if option is not None:
            sensor[field] = option
    if models and (sensor["cells"] is None or sensor["resolution"] is None):
        observation = next(iter(models.values())).observation
        sensor["cells"] = sensor["cells"] or observation.shape[0]
        sensor["resolution"] = sensor["resolution"] or observation.resolution
    spec = parse_evaluation_spec(data)
    validate_filters(filters, make_dynamics(spec.dynamics.name, dict(spec.dynamics.parameters)), sources)
    for name in filters:
        sensor_for(spec, name, models)  # refuse a missing observation size before Ray starts
    return spec, sources
