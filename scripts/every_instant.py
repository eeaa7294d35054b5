"""Whether h_lc and the lane's h stay >= 0 inside every hold: the one-step sampled LCCBF beside the
every-instant one (``instants=``), from the same states, under worst-case commands.

For each control period, ``--states`` states of the every-instant filter's set (S_lc ∩ S~ with
h_lc and h above the filter's margins; the instants at most ``--spacing`` s apart) are driven for
``--duration`` s by five command patterns (full lock either way, bang-bang at 0.2 s and 1 s,
uniform random, all beyond the steering limit) through each filter on model (3). h_lc and h are
checked at 64 instants inside every hold. The table gives the minima, the filter's activity and
singular updates, its margins as a fraction of the barriers' largest value, and the fraction of
S_lc ∩ S~ that the every-instant filter's set keeps. Writes ``--out``.

    python scripts/every_instant.py [--dt 0.01 0.05 0.1 0.2 0.5] [--states 2000]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.experiments import every_instant
from agents.reporting.files import check_out_file, write_text_atomic
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", nargs="+", type=float, default=[0.01, 0.02, 0.05, 0.1, 0.2, 0.5])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--duration", type=float, default=10.0, help="s of each episode")
    parser.add_argument("--spacing", type=float, default=0.002, help="s between instants")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/every_instant.json"))
    args = parser.parse_args(argv)
    try:
        checks.integer("--states", args.states, 1, 10**6)
        checks.in_range("--duration", args.duration, 0.0, 1e3, "s")
        for dt in args.dt:
            every_instant.checked_instants(dt, args.spacing, args.seed)
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    p, u_max = Params(), steering_limit(DEFAULT_DELTA_MAX)
    rows = [
        row for dt in progress(args.dt, "dt") for row in every_instant.compare(p, dt, args, u_max)
    ]
    print_table(
        rows,
        [
            ("dt (s)", lambda r: f"{r['dt']:g}"),
            ("filter", lambda r: r["filter"]),
            ("instants", lambda r: r["instants"] or "-"),
            *every_instant.HOLD_COLUMNS,
            ("margins / d", lambda r: f"{r['margin_h_lc']:.3f}, {r['margin_h']:.3f}"),
            ("set kept", lambda r: f"{r['set_fraction']:.3f}"),
        ],
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out, json.dumps({"rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")
    return rows


if __name__ == "__main__":
    main(parse_args())
