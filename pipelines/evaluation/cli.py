"""`orncbf evaluate SPEC --checkpoint URI [--filters …] [--margin δ] --out DIR`.

Checkpoints are named by their variant (an `orn` checkpoint drives the `orn` filter);
`--server URL` takes a learned filter's payloads from a running model server instead.
Every argument, the spec and the filter list are checked before Ray starts.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from schemas.evaluation import EvaluationSpec, EvaluationSpecError, parse_evaluation_spec
from schemas.spec_file import read_spec_file

TOKEN_VARIABLE = "ORNCBF_AUTH_TOKEN"  # the model server's bearer token, as `orncbf serve` reads it


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from orncbf.evaluation.filters import METHOD_NAMES

    parser.add_argument("spec", type=Path, help="evaluation spec (.yaml, .yml or .json), e.g. specs/evaluate/*.yaml")
    parser.add_argument(
        "--checkpoint", action="append", default=[], metavar="URI", help="a checkpoint directory (repeat: orn and on)"
    )
    parser.add_argument(
        "--server", action="append", default=[], metavar="URL", help="a model server serving a learned filter"
    )
    parser.add_argument("--filters", help=f"comma-separated, from {', '.join(METHOD_NAMES)} (default: the spec's)")
    parser.add_argument("--out", required=True, type=Path, help="output directory")
    parser.add_argument("--count", type=int, help="at most this many scenarios per set (quick runs)")
    parser.add_argument("--oracle-scenarios", type=int, help="scenarios per set for the oracle (overrides the spec)")
    parser.add_argument(
        "--margin", type=float, help="δ >= 0 (m) the learned filters subtract from h (default: each checkpoint's)"
    )
    parser.add_argument("--workers", type=int, help="Ray actors (default: one per CPU of the cluster)")
    parser.add_argument("--address", help="join this Ray cluster; default: start a local one")
    parser.add_argument("--in-process", action="store_true", help="no Ray: run every scenario in this process")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def load_spec(path: Path) -> EvaluationSpec:
    return parse_evaluation_spec(read_spec_file(path, EvaluationSpecError), source=str(path))


def adjusted(spec: EvaluationSpec, args: argparse.Namespace) -> EvaluationSpec:
    """The spec with the command line's --count, --oracle-scenarios and --margin applied."""
    data = spec.model_dump(mode="json")
    if args.count is not None:
        if args.count < 1:
            raise ValueError(f"--count must be >= 1, got {args.count}")
        for scenario_set in data["sets"]:
            scenario_set["count"] = min(scenario_set["count"], args.count)
    if args.oracle_scenarios is not None:
        data["oracle"]["scenarios"] = args.oracle_scenarios
    if args.margin is not None:
        if not 0 <= args.margin < math.inf:  # NaN fails too
            raise ValueError(f"--margin must be a finite number >= 0 (metres subtracted from h), got {args.margin}")
        data["margin"] = args.margin
    return parse_evaluation_spec(data)


def learned_sources(args: argparse.Namespace) -> dict[str, Any]:
    """{variant: LearnedSource} from --checkpoint and --server (with the token of $ORNCBF_AUTH_TOKEN,
    where set); one per variant."""
    from orncbf.evaluation.learned import LearnedSource
    from orncbf.evaluation.runner import describe_source

    sources: dict[str, Any] = {}
    token = os.environ.get(TOKEN_VARIABLE)
    given = [LearnedSource(uri) for uri in args.checkpoint]
    given += [LearnedSource(url, server=True, token=token) for url in args.server]
    for source in given:
        variant = describe_source(source).variant
        if variant in sources:
            first = sources[variant].uri
            raise ValueError(f"two learned models of variant {variant!r} ({first} and {source.uri}); give one")
        sources[str(variant)] = source
    return sources


def run(args: argparse.Namespace) -> int:
    from orncbf.dynamics import make_dynamics
    from orncbf.evaluation.filters import METHOD_NAMES, validate_filters
    from orncbf.evaluation.learned import learned_margin
    from orncbf.evaluation.runner import describe_source, sensor_for

    spec = adjusted(load_spec(args.spec), args)
    filters = tuple(f.strip() for f in args.filters.split(",") if f.strip()) if args.filters else spec.filters
    if not filters:
        raise ValueError(f"--filters {args.filters!r} names no filter; accepted: {', '.join(METHOD_NAMES)}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    dynamics = make_dynamics(spec.dynamics.name, dict(spec.dynamics.parameters))
    sources = learned_sources(args)
    validate_filters(filters, dynamics, sources)
    models = {name: describe_source(source) for name, source in sources.items()}
    for name in filters:
        sensor_for(spec, name, models)  # refuse a missing observation size before Ray starts

    from pipelines.evaluation.execute import Execution, execute
    from pipelines.evaluation.outputs import write_outputs

    execution = Execution(args.in_process, args.address, args.workers, progress=not args.no_progress)
    results, wall, workers = execute(spec, sources, filters, execution)
    plain_sources = {
        name: {"uri": s.uri, "server": s.server, "margin": learned_margin(spec, models[name])}
        for name, s in sources.items()
    }
    table = write_outputs(args.out, spec, filters, plain_sources, results, wall, workers)
    for set_name, per_filter in table.items():
        for rate in ("collision", "success"):
            rates = ", ".join(f"{name} {100 * s[rate]['rate']:.0f}%" for name, s in per_filter.items() if s["runs"])
            print(f"{set_name}: {rate} {rates}")
    print(f"wrote {args.out / 'results.json'}, {args.out / 'results.md'} and {args.out / 'figures'}")
    return 0
