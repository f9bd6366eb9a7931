"""`orncbf margin-sweep SPEC --checkpoint URI --margins 0,0.05,0.1 --out DIR`: safety against δ.

Runs the same scenarios once per margin δ (the learned filters' h − δ, as
`orncbf evaluate --margin δ`), each into DIR/margin_<δ>/ with the usual outputs, then
writes DIR/sweep.json (per δ, set and filter: collision, success, stalled and timeout
rates with 95 % intervals; per learned filter the δ the rule of
`orncbf.evaluation.margin_choice` chooses) and DIR/margin_sweep.png (collision and success
rate against δ, the checkpoint's calibrated δ marked). Sweep on a development seed, then put
the chosen δ in the spec's `margin` and report on other seeds.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

RATES = ("collision", "success", "stalled", "timeout")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from pipelines.evaluation import cli

    cli.add_arguments(parser)
    parser.add_argument("--margins", required=True, help="comma-separated δ >= 0 in metres, e.g. 0,0.05,0.1,0.2")


def margins_from(text: str) -> list[float]:
    """The δ list of `--margins`: finite, >= 0, no repeats."""
    from pipelines.evaluation.sweep_options import parse_list

    margins = parse_list("--margins", text, float, "0,0.05,0.1")
    bad = [m for m in margins if not 0 <= m < math.inf]
    if bad:
        raise ValueError(f"--margins must be finite numbers >= 0 (metres subtracted from h), got {bad}")
    if len(set(margins)) != len(margins):
        raise ValueError(f"--margins {text!r} names a margin twice")
    return sorted(margins)


def run(args: argparse.Namespace) -> int:
    from orncbf.checkpoints.read import read_manifest
    from orncbf.evaluation.figures import plot_margin_sweep
    from orncbf.evaluation.filters import LEARNED
    from orncbf.evaluation.margin_choice import choose_margin
    from orncbf.evaluation.methods import split_method
    from pipelines.evaluation import cli

    if args.margin is not None:
        raise ValueError("give the margins with --margins, not --margin")
    margins = margins_from(args.margins)
    out: Path = args.out
    rows: list[dict[str, Any]] = []
    for margin in margins:
        one = argparse.Namespace(**{**vars(args), "margin": margin, "out": out / f"margin_{margin:g}"})
        cli.run(one)
        document = json.loads((one.out / "results.json").read_text())
        for set_name, per_filter in document["summary"].items():
            for filter_name, summary in per_filter.items():
                if summary["runs"]:
                    rates = {rate: summary[rate] for rate in RATES if rate in summary}
                    rows.append(
                        {"margin": margin, "set": set_name, "filter": filter_name, "runs": summary["runs"], **rates}
                    )
    calibrated = {uri: read_manifest(uri)[1].delta for uri in args.checkpoint}
    learned = sorted({row["filter"] for row in rows if split_method(row["filter"])[0] in LEARNED})
    chosen = {name: choose_margin(rows, name) for name in learned}
    sweep = {"spec": str(args.spec), "checkpoints": calibrated, "margins": margins, "rows": rows, "chosen": chosen}
    (out / "sweep.json").write_text(json.dumps(sweep, indent=1, allow_nan=False) + "\n")
    marked = next(iter(calibrated.values()), None)
    plot_margin_sweep(
        out / "margin_sweep.png", rows, calibrated=marked, title=f"{Path(args.spec).stem}: rates against δ"
    )
    for row in rows:
        print(
            f"δ = {row['margin']:g} {row['set']} {row['filter']}: collision {100 * row['collision']['rate']:.0f}% "
            f"success {100 * row['success']['rate']:.0f}%"
        )
    for name, choice in chosen.items():
        print(
            f"chosen δ for {name}: {choice['margin']:g} ({choice['collisions']} collisions and "
            f"{choice['successes']} successes in {choice['runs']} runs; fewest collisions, then most successes, "
            "then smallest δ)"
        )
    print(f"wrote {out / 'sweep.json'} and {out / 'margin_sweep.png'}")
    return 0
