"""Whether the lane's h stays >= 0 inside every hold on a road with curvature jumps: today's
sampled LCCBF beside the every-instant LCCBF with a preview (``instants=``, ``preview=``), from
the same states, under worst-case commands.

On ``curve-jump`` (a straight of 10 m, then an arc of radius 100 m entered and left by 0.1 m
clothoids: the curvature changes at 0.1 1/m^2, faster than the lag can follow), for each control
period and each kind of start (``--starts``: at s = 0, or at arc lengths uniform on [0, 80] m,
some right at a jump), ``--states`` states of S_lc ∩ S~ of the narrowed lane in which the
every-instant filter's margins hold at every preview (its instants at most ``--spacing`` s
apart) are driven for ``--duration`` s by five command patterns (full lock either way,
bang-bang at 0.2 s and 1 s, uniform random, all beyond the steering limit) through each filter
on the road's small-angle model. h_lc at the road's own curvature (``e - l kappa``), the
previewed barrier (at ``e - l kappa_P``, the theorem's) and h are checked at 64 instants inside
every hold. Writes ``--out``.

    python scripts/preview.py [--dt 0.01 0.05] [--states 2000] [--preview 0.05 0.3]
        [--starts origin random] [--radius 100]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents.experiments import every_instant, preview
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params
from lanekeep_env.model.preview import PREVIEW_MAX
from lanekeep_env.road import curve_jump


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", nargs="+", type=float, default=[0.01, 0.05])
    parser.add_argument("--preview", nargs="+", type=float, default=[0.05, 0.3], help="s")
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--radius", type=float, default=100.0, help="m, of curve-jump's arc")
    parser.add_argument(
        "--starts", nargs="+", default=["origin", "random"], choices=["origin", "random"]
    )
    parser.add_argument("--duration", type=float, default=10.0, help="s of each episode")
    parser.add_argument("--spacing", type=float, default=0.002, help="s between instants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/preview.json"))
    args = parser.parse_args(argv)
    try:
        checks.integer("--states", args.states, 1, 10**6)
        curve_jump(radius=args.radius)  # its range, as the road checks it
        checks.in_range("--duration", args.duration, 0.0, 1e3, "s")
        for value in args.preview:
            checks.in_range("--preview", value, 0.0, PREVIEW_MAX, "s")
        for dt in args.dt:
            every_instant.checked_instants(dt, args.spacing, args.seed)
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    started = time.perf_counter()
    p, u_max, rd = Params(), steering_limit(DEFAULT_DELTA_MAX), curve_jump(radius=args.radius)
    rows = [
        row for dt in progress(args.dt, "dt") for row in preview.compare(p, rd, dt, args, u_max)
    ]
    print_table(
        rows,
        [
            ("dt (s)", lambda r: f"{r['dt']:g}"),
            ("filter", lambda r: r["filter"]),
            ("instants", lambda r: r["instants"] or "-"),
            ("preview (s)", lambda r: "-" if r["preview"] is None else f"{r['preview']:g}"),
            ("start", lambda r: r["start"]),
            *every_instant.HOLD_COLUMNS,
            ("min B_P", lambda r: "-" if r["min_b_p"] is None else f"{r['min_b_p']:+.2e}"),
            ("set kept", lambda r: f"{r['set_fraction']:.3f}"),
        ],
    )
    settings = {k: v for k, v in vars(args).items() if k != "out"}
    write_record(args.out, started, **settings, rows=rows)
    return rows


if __name__ == "__main__":
    main(parse_args())
