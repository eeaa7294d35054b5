"""Violation rates of every filter on curved roads, with and without the feedforward's xi term.

A grid of evaluation cells (``agents.evaluation``): from states drawn uniformly from S_lc ∩ S~
(in the lane narrowed for the road's curvature, the filters' lane), for 10 s, the nominal
controller (4) with its curvature feedforward (``linear``) and the worst-case commands of
``scripts/zoh_safety.py`` (``adversarial``: full lock either way, bang-bang every 0.2 s and
1 s, a quarter of the episodes each) drive the car on each road at each control period, under
no filter, the lag-free CBF, LCCBF with the full feedforward ``l kappa + xi l dkappa/dt``, with
the curvature only (no xi term) and with none, BSCBF and HOCBF. A second grid shrinks the
radius of the ``curve`` road until the env refuses it. ``random`` draws one road per episode.

    python scripts/curved_roads.py [--episodes 1000] [--roads curve s-curve random curve-jump]
        [--periods 0.01 0.05] [--radii 500 200 100 50 30 20 12 10] [--filters none lccbf ...]
        [--out results/curved_roads.json]
    python scripts/curved_roads.py --markdown results/curved_roads.json  # the README's tables

A filter is named ``barrier[:feedforward]`` (``lccbf:curvature``; the feedforward is ``full`` by
default). The fused path runs every cell (the ``fast`` extra); the numpy path gives the same
numbers, slower.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path
from typing import Any

from common import check_out_file, pooled, print_table, progress, saved_record, write_record

from agents import evaluation
from lanekeep_env.core import checks
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.road.centerline import KAPPA_MAX
from lanekeep_env.road.named import RADIUS_MAX, ROAD_NAMES

FILTERS = ("none", "cbf", "lccbf", "lccbf:curvature", "lccbf:none", "bscbf", "hocbf")
RADIUS_FILTERS = ("cbf", "lccbf", "lccbf:curvature")
ADVERSARIAL = ("limit", "limit:-1", "bangbang:0.2", "bangbang:1")
GROUPS = {"linear": ("linear",), "adversarial": ADVERSARIAL}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000, help="per cell and controller group")
    parser.add_argument("--roads", nargs="+", default=["curve", "s-curve", "random", "curve-jump"],
                        choices=[r for r in ROAD_NAMES if r != "straight"])  # fmt: skip
    parser.add_argument("--periods", nargs="+", type=float, default=[0.01, 0.05])
    parser.add_argument("--radii", nargs="+", type=float,
                        default=[500, 200, 100, 50, 30, 20, 12, 10])  # fmt: skip
    parser.add_argument("--filters", nargs="+", default=list(FILTERS), help="barrier[:feedforward]")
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
        args.record = saved_record(args.markdown, "--markdown", ("rows",),
                                   "a run saved by this script")  # fmt: skip
        return
    check_out_file(args.out)
    if args.episodes < len(ADVERSARIAL) or args.episodes % len(ADVERSARIAL):
        raise ValueError(f"--episodes {args.episodes}: must be a positive multiple of "
                         f"{len(ADVERSARIAL)}, one share for each adversarial command")
    for name in args.filters:
        barrier, feedforward = _filter(name)
        checks.choice("--filters barrier", barrier, evaluation.FILTER_NAMES)
        checks.choice("--filters feedforward", feedforward, FEEDFORWARDS)
    for radius in args.radii:
        checks.in_range("--radii", radius, 1.0 / KAPPA_MAX, RADIUS_MAX, "m", low_open=False)
    for dt in args.periods:
        evaluation.Cell(road="curve", dt=dt, seed=args.seed, episodes=args.episodes)


def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.markdown:
        record = args.record
        print(markdown(record["rows"]))
        return record
    started = time.perf_counter()
    filters = [_filter(name) for name in args.filters]
    grid = [(rd, None, dt, flt) for rd in args.roads for dt in args.periods for flt in filters]
    grid += [("curve", r, dt, flt) for r in args.radii for dt in args.periods for flt in filters
             if f"{flt[0]}:{flt[1]}".removesuffix(":full") in RADIUS_FILTERS]  # fmt: skip
    rows = [row for key in progress(grid, "cells") for row in group_rows(*key, args)]
    roads = [r for r in rows if r["radius"] is None]
    print_table(roads, COLUMNS, title="violation rates on curved roads")
    print_table([r for r in rows if r["radius"] is not None], COLUMNS,
                title="as the curve's radius shrinks")  # fmt: skip
    return write_record(args.out, started, episodes=args.episodes, seed=args.seed, rows=rows)


def _filter(name: str) -> tuple[str, str]:
    barrier, colon, feedforward = name.partition(":")
    return barrier, feedforward if colon else "full"


def group_rows(
    road: str, radius: float | None, dt: float, flt: tuple[str, str], args: argparse.Namespace
) -> list[dict[str, Any]]:
    """One row per controller group for a road, period and filter."""
    rows = []
    for group, controllers in GROUPS.items():
        base = {"road": road, "radius": radius, "dt": dt, "filter": flt[0],
                "feedforward": flt[1] if flt[0] != "none" else None, "controller": group}
        try:
            summaries = [run_cell(road, radius, dt, flt, c, args.episodes // len(controllers),
                                  args.seed) for c in controllers]  # fmt: skip
        except ValueError as error:  # a radius the car or the lane cannot take
            if radius is None:
                raise
            rows.append({**base, "refused": str(error).split(": ", 1)[-1]})
            continue
        rows.append({**base, **pooled(summaries)})
    return rows


def run_cell(road: str, radius: float | None, dt: float, flt: tuple[str, str], controller: str,
             episodes: int, seed: int) -> dict[str, Any]:  # fmt: skip
    cell = evaluation.Cell(
        controller=controller, filter=flt[0], feedforward=flt[1], road=road, radius=radius,
        dt=dt, init_set="lccbf", episodes=episodes, seed=seed,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states are counted
        return evaluation.summarize(cell, evaluation.evaluate(cell))


def _label(r: dict[str, Any]) -> str:
    return r["filter"] if r["filter"] in ("none",) else f"{r['filter']} ({r['feedforward']})"


COLUMNS = [
    ("road", lambda r: r["road"] + (f" R={r['radius']:g}" if r["radius"] else "")),
    ("dt (s)", lambda r: f"{r['dt']:g}"), ("filter", _label),
    ("nominal", lambda r: r["controller"]),
    ("left the lane", lambda r: r.get("refused") or f"{r['violations']}/{r['episodes']}"),
    ("min h", lambda r: None if "refused" in r else f"{r['min_h']:+.1e}"),
    ("singular", lambda r: r.get("singular")),
]  # fmt: skip


def markdown(rows: list[dict[str, Any]]) -> str:
    """Two tables: episodes out of the lane per road and period (``linear / adversarial``), and
    as the radius shrinks (with the smallest h), from a saved run's rows."""
    cell = {(r["road"], r["radius"], r["dt"], _label(r), r["controller"]): r for r in rows}
    roads = sorted({(r["road"], r["dt"]) for r in rows if r["radius"] is None},
                   key=lambda k: (ROAD_ORDER.index(k[0]), k[1]))  # fmt: skip
    labels = list(dict.fromkeys(_label(r) for r in rows if r["radius"] is None))
    lines = ["| filter | " + " | ".join(f"{rd} {dt:g} s" for rd, dt in roads) + " |",
             "| --- " * (len(roads) + 1) + "|"]  # fmt: skip
    for label in labels:
        counts = [_pair(cell, (rd, None, dt, label)) for rd, dt in roads]
        lines.append(f"| {label} | " + " | ".join(counts) + " |")
    radii = sorted({(r["radius"], r["dt"]) for r in rows if r["radius"] is not None},
                   key=lambda k: (-k[0], k[1]))  # fmt: skip
    shrinking = list(dict.fromkeys(_label(r) for r in rows if r["radius"] is not None))
    lines += ["", "| R (m) | dt (s) | " + " | ".join(shrinking) + " |",
              "| --- " * (len(shrinking) + 2) + "|"]  # fmt: skip
    for radius, dt in radii:
        row = [_pair(cell, ("curve", radius, dt, label), with_h=True) for label in shrinking]
        lines.append(f"| {radius:g} | {dt:g} | " + " | ".join(row) + " |")
    return "\n".join(lines)


ROAD_ORDER = ["curve", "s-curve", "random", "curve-jump", "spiral", "straight"]


def _pair(cell: dict, key: tuple, with_h: bool = False) -> str:
    linear, adversarial = (cell.get((*key, group)) for group in GROUPS)
    if linear is None or adversarial is None:
        return "-"
    if "refused" in linear:
        return "refused"
    text = f"{linear['violations']} / {adversarial['violations']}"
    return text + (f" (h {min(linear['min_h'], adversarial['min_h']):+.0e})" if with_h else "")


if __name__ == "__main__":
    main(parse_args())
