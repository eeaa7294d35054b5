"""Does LCCBF keep the car in the lane under gusts when it is given their bound? Today's filter
beside the every-instant filter with ``disturbance_bound=`` (docs/guarantees.md).

The env's gusts (a value drawn uniformly within ``±D`` on ``--channel``, held 1 s) at each
``--bound D``; for each, four filters: today's LCCBF from S_lc ∩ S~; today's LCCBF from the
robust filter's set (S_lc ∩ S~ with both barriers above the robust filter's floor, drawn as
the lane narrowed by ``start margin``); the robust every-instant LCCBF from its own set, where
it is proven; and the robust LCCBF from S_lc ∩ S~, where it is not (some starts lie below its
floor). ``--episodes`` a group: the nominal controller (4), and the adversarial commands
(full lock either way, bang-bang at 0.2 s and 1 s). A bound whose buffer leaves no state is
refused, with the reason. Writes ``--out``.

    python scripts/gusts.py [--bound 0.1 0.2 0.5 1.0] [--episodes 10000] [--dt 0.01]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from agents.experiments import gusts
from agents.experiments.adversarial import check_episodes
from agents.experiments.every_instant import checked_instants
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DISTURBANCE_MAX


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    gusts.add_arguments(parser, "results/gusts.json")
    args = parser.parse_args(argv)
    try:
        check_episodes(args.episodes)
        args.count = checked_instants(args.dt, args.spacing, args.seed)
        for bound in args.bound:  # each as a cell's disturbance takes it, > 0
            checks.in_range("--bound", bound, 0.0, DISTURBANCE_MAX, "")
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    count = args.count
    base = {"episodes": args.episodes, "seed": args.seed}
    grid = [(bound, variant) for bound in args.bound for variant in gusts.VARIANTS]
    rows = [
        row
        for bound, variant in progress(grid, "cells")
        for row in gusts.variant_rows(variant, bound, args.channel, args.dt, count, base)
    ]
    print_table(rows, gusts.COLUMNS)
    fields = {"dt": args.dt, "instants": count, "episodes": args.episodes, "seed": args.seed}
    return write_record(args.out, started, **fields, rows=rows)


if __name__ == "__main__":
    main(parse_args())
