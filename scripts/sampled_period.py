"""The longest control period at which the sampled LCCBF filter keeps the car's box in its lane.

For each lag ``xi`` and speed ``V`` of the grid (Table I otherwise), ``--states`` initial states
drawn from S_lc ∩ S~ are driven for 10 s by worst-case nominal commands (full lock either way,
bang-bang at 0.2 s and 1 s, and uniform random commands) through the sampled LCCBF filter, at
control periods of increasing length. The lane CBF h is checked at every update and at
``--between`` instants inside every hold (the exact solution of model (3) under the held
command). A period passes when h >= -1e-9 everywhere (the guarantee: h >= 0 keeps the box in);
the table gives the longest period that passes, and the longest at which no corner left the
lane. ``lanekeep_env.model.design.sampled_period_limit`` is the rule drawn from it. Writes
``--out``.

    python scripts/sampled_period.py [--xi 0.1 0.3 0.6] [--V 5 10 20 30] [--states 500]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.experiments import sampled_period
from agents.reporting.files import write_text_atomic
from agents.reporting.tables import print_table, progress
from lanekeep_env.core.params import Params


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--xi", nargs="+", type=float, default=[0.1, 0.3, 0.6])
    parser.add_argument("--V", nargs="+", type=float, default=[5.0, 10.0, 20.0, 30.0])
    parser.add_argument("--states", type=int, default=500)
    parser.add_argument("--between", type=int, default=8, help="checks inside each hold")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/sampled_period.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    grid = [(xi, V) for xi in args.xi for V in args.V]
    rows = [
        sampled_period.longest_periods(Params(xi=xi, V=V), args)
        for xi, V in progress(grid, "xi, V")
    ]
    print_table(
        rows,
        [
            ("xi (s)", lambda r: f"{r['xi']:g}"),
            ("V (m/s)", lambda r: f"{r['V']:g}"),
            ("h >= 0 up to dt (s)", lambda r: r["guarantee_dt"]),
            ("in the lane up to dt (s)", lambda r: r["in_lane_dt"]),
            ("first failure: min h", lambda r: r["first_failure_min_h"]),
        ],
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        args.out, json.dumps({"periods": sampled_period.PERIODS, "rows": rows}, indent=2) + "\n"
    )
    print(f"wrote {args.out}")
    return rows


if __name__ == "__main__":
    main(parse_args())
