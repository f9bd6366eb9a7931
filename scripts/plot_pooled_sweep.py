"""Collision and success rate against δ, pooled over several compact results per δ.

    python scripts/plot_pooled_sweep.py OUT.png --title T --label L DELTA=FILE[,FILE...] ...

Each DELTA=FILES pools the runs of one filter (`--filter`, default orn) over the files'
sets, so that development runs split over seeds read as one set; the counts get Wilson 95 %
intervals as every rate in results.json does. docs/evaluation.md's quickstart recipe sweep:

    python scripts/plot_pooled_sweep.py docs/evaluation/safety/quickstart_recipes/D_dev_margin_sweep.png \\
        --label "orn (D), dev 1000 + 1001" --calibrated 0.033 \\
        0.033=D_dev1000.json,D_dev1001.json 0.12=D_dev1000_margin_0.12.json,D_dev1001_margin_0.12.json ...
(file names relative to --dir, default docs/evaluation/safety/quickstart_recipes)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).parents[1]
sys.path.insert(0, str(REPO))

from orncbf.evaluation.figures import plot_margin_sweep  # noqa: E402
from orncbf.evaluation.metrics import wilson_interval  # noqa: E402


def pooled_row(margin: float, files: list[Path], filter_name: str, label: str) -> dict:
    runs, counts = 0, {"collision": 0, "success": 0}
    for path in files:
        for per_filter in json.loads(path.read_text())["summary"].values():
            summary = per_filter.get(filter_name)
            if not summary or not summary["runs"]:
                continue
            runs += summary["runs"]
            for rate in counts:
                counts[rate] += summary[rate]["count"]
    if runs == 0:
        raise SystemExit(f"δ = {margin}: no {filter_name} runs in {[str(f) for f in files]}")
    rates = {k: {"count": v, "rate": v / runs, "ci95": list(wilson_interval(v, runs))} for k, v in counts.items()}
    return {"margin": margin, "set": label, "filter": filter_name, "runs": runs, **rates}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path)
    parser.add_argument("pairs", nargs="+", help="DELTA=FILE[,FILE...]")
    parser.add_argument("--dir", type=Path, default=REPO / "docs/evaluation/safety/quickstart_recipes")
    parser.add_argument("--filter", default="orn")
    parser.add_argument("--label", default="pooled")
    parser.add_argument("--title", default="rates against δ")
    parser.add_argument("--calibrated", type=float, help="mark this δ (the certified one)")
    args = parser.parse_args()
    rows = []
    for pair in args.pairs:
        margin, _, names = pair.partition("=")
        files = [args.dir / name for name in names.split(",") if name]
        row = pooled_row(float(margin), files, args.filter, args.label)
        rows.append(row)
        print(
            f"δ = {row['margin']:g}: {row['runs']} runs, collisions {row['collision']['count']}, "
            f"reached {row['success']['count']}"
        )
    plot_margin_sweep(args.out, rows, calibrated=args.calibrated, title=args.title)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
