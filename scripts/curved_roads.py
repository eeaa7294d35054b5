"""Violation rates of every filter on curved roads, with and without the feedforward's xi term.

A grid of evaluation cells (`agents.evaluation`): from states drawn uniformly from S_lc ∩ S~
(in the lane narrowed for the road's curvature, the filters' lane), for 10 s, the nominal
controller (4) with its curvature feedforward (`linear`) and the worst-case commands of
`scripts/zoh_safety.py` (`adversarial`: full lock either way, bang-bang every 0.2 s and
1 s, a quarter of the episodes each) drive the car on each road at each control period, under
no filter, the lag-free CBF, LCCBF with the full feedforward `l kappa + xi l dkappa/dt`, with
the curvature only (no xi term) and with none, BSCBF and HOCBF. A second grid shrinks the
radius of the `curve` road until the env refuses it. `random` draws one road per episode.

    python scripts/curved_roads.py [--episodes 1000] [--roads curve s-curve random curve-jump]
        [--periods 0.01 0.05] [--radii 500 200 100 50 30 20 12 10] [--filters none lccbf ...]
        [--out results/curved_roads.json]
    python scripts/curved_roads.py --markdown results/curved_roads.json  # docs/curved_roads.md's

A filter is named `barrier[:feedforward]` (`lccbf:curvature`; the feedforward is `full` by
default). The fused path runs every cell (the `fast` extra); the numpy path gives the same
numbers, slower.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.experiments import curved_roads
from agents.experiments.adversarial import check_episodes
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file, rendered, saved_record
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.road.centerline import KAPPA_MAX
from lanekeep_env.road.named import RADIUS_MAX, ROAD_NAMES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000, help="per cell and controller group")
    parser.add_argument(
        "--roads",
        nargs="+",
        default=["curve", "s-curve", "random", "curve-jump"],
        choices=[r for r in ROAD_NAMES if r != "straight"],
    )
    parser.add_argument("--periods", nargs="+", type=float, default=[0.01, 0.05])
    parser.add_argument(
        "--radii", nargs="+", type=float, default=[500, 200, 100, 50, 30, 20, 12, 10]
    )
    parser.add_argument(
        "--filters", nargs="+", default=list(curved_roads.FILTERS), help="barrier[:feedforward]"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/curved_roads.json"))
    parser.add_argument("--markdown", type=Path, help="print a saved run's tables as markdown")
    args = parser.parse_args(argv)
    try:
        check(args)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def check(args: argparse.Namespace) -> None:
    """Every argument checked before any work: only a radius too sharp for the car is a row."""
    if args.markdown is not None:
        what = "a run saved by this script"
        args.record = saved_record(args.markdown, "--markdown", ("rows",), what)
        args.text = rendered(
            args.record,
            lambda r: curved_roads.markdown(r["rows"]),
            "--markdown",
            args.markdown,
            what,
        )
        return
    check_out_file(args.out)
    check_episodes(args.episodes)
    for name in args.filters:
        barrier, feedforward = curved_roads.parse_filter(name)
        checks.choice("--filters barrier", barrier, evaluation.FILTER_NAMES)
        checks.choice("--filters feedforward", feedforward, FEEDFORWARDS)
    for radius in args.radii:
        checks.in_range("--radii", radius, 1.0 / KAPPA_MAX, RADIUS_MAX, "m", low_open=False)
    for dt in args.periods:
        evaluation.Cell(road="curve", dt=dt, seed=args.seed, episodes=args.episodes)


def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.markdown:
        print(args.text)
        return args.record
    started = time.perf_counter()
    filters = [curved_roads.parse_filter(name) for name in args.filters]
    grid = [(rd, None, dt, flt) for rd in args.roads for dt in args.periods for flt in filters]
    grid += [
        ("curve", r, dt, flt)
        for r in args.radii
        for dt in args.periods
        for flt in filters
        if f"{flt[0]}:{flt[1]}".removesuffix(":full") in curved_roads.RADIUS_FILTERS
    ]
    rows = [
        row
        for key in progress(grid, "cells")
        for row in curved_roads.group_rows(*key, args.episodes, args.seed)
    ]
    roads = [r for r in rows if r["radius"] is None]
    print_table(roads, curved_roads.COLUMNS, title="violation rates on curved roads")
    print_table(
        [r for r in rows if r["radius"] is not None],
        curved_roads.COLUMNS,
        title="as the curve's radius shrinks",
    )
    return write_record(args.out, started, episodes=args.episodes, seed=args.seed, rows=rows)


if __name__ == "__main__":
    main(parse_args())
