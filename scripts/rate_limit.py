"""Which states can LCCBF serve when the steering motor is rate-limited? Today's filter beside
the every-instant one that respects the limit (``steer_rate_max=``), on the env's rate-limited
car (docs/guarantees.md).

``--states`` states of S_lc ∩ S~ (Table I), each driven ``--duration`` s by five command
patterns (full lock either way, bang-bang at 0.2 s and 1 s, uniform random; all beyond the
steering limit) on the env's car with ``steer_rate_max`` at each ``--rate``, through today's
LCCBF and through the rate-aware one (instants at most ``--spacing`` s apart), from the same
states. The table gives the episodes that left the lane, those with a singular update, those
that left without one (which the theorem excludes for the rate-aware filter), the least h of
the episodes without one, the filter's activity, and the share of the states served (no
singular update under any pattern). A third row at each rate drives as many states drawn
uniformly in the rate-invariant filter's proven set (``rate_invariant=True``) through it, and
gives the share of the starts of S_lc ∩ S~ that lie in that set. Writes ``--out``, with the
starts, which were served and the sets, for ``scripts/rate_limit_figure.py``.

    python scripts/rate_limit.py [--rate 2 1 0.5] [--states 2000] [--dt 0.01]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents.experiments import rate_limit
from agents.experiments.every_instant import checked_instants
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.core.limits import RATE_MAX


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", nargs="+", type=float, default=[2.0, 1.0, 0.5])
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--spacing", type=float, default=0.002, help="s between instants")
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--duration", type=float, default=10.0, help="s of each episode")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/rate_limit.json"))
    args = parser.parse_args(argv)
    try:
        checks.integer("--states", args.states, 1, 10**6)
        checks.in_range("--duration", args.duration, 0.0, 1e3, "s")
        args.count = checked_instants(args.dt, args.spacing, args.seed)
        for rate in args.rate:
            checks.in_range("--rate", rate, 0.0, RATE_MAX, "rad/s")
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    count = args.count
    starts = rate_limit.starts_of(args)
    rows = [
        row
        for rate in progress(args.rate, "rates")
        for row in rate_limit.compare(rate, args.dt, count, starts, args)
    ]
    print_table(rows, rate_limit.COLUMNS)
    fields = {"dt": args.dt, "instants": count, "duration": args.duration, "seed": args.seed}
    return write_record(args.out, started, **fields, starts=starts.tolist(), rows=rows)


if __name__ == "__main__":
    main(parse_args())
