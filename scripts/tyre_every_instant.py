"""Whether the tyre model's barriers stay >= 0 inside every hold: the one-step tyre-model LCCBF
beside the every-instant one (``tyres=`` with ``instants=``), from the same states, under
worst-case commands, on the filter's own linear model.

For each control period, ``--states`` states of the tyre LCCBF's set S_lc ∩ S~ (the chassis in
steady cornering; the every-instant filter asks no margin at the update, and its theorem
starts anywhere in the set) are driven for ``--duration`` s by five command patterns (full lock
either way, bang-bang at 0.2 s and 1 s, uniform random, all beyond the steering limit) through
each filter, with the instants at most ``--spacing`` s apart. With ``--bound`` the
every-instant filter is also run given that disturbance bound on the lateral velocity (m/s),
the disturbance held over each hold at either end of it; with ``--rate``, given that
steering-rate limit (rad/s). The
lane's barrier h and the filter's own B are checked at 64 instants inside every hold. The
table gives their minima over every episode, and over the episodes the filter was feasible in
at every update so far (what the theorem covers; a singular update sends the one-step filter's
command), the share of episodes feasible throughout, the filter's activity and its singular
updates. Writes ``--out``.

    python scripts/tyre_every_instant.py [--dt 0.01 0.02 0.05 0.1 0.2 0.5] [--states 2000]
        [--bound 0.2] [--rate 1.0]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from agents.experiments import every_instant, tyre_every_instant
from agents.reporting.benchmarks import machine
from agents.reporting.files import check_out_file, write_text_atomic
from agents.reporting.tables import print_table, progress
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params
from lanekeep_env.model.vehicle import TYRES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", nargs="+", type=float, default=[0.01, 0.02, 0.05, 0.1, 0.2, 0.5])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--duration", type=float, default=10.0, help="s of each episode")
    parser.add_argument("--spacing", type=float, default=0.002, help="s between instants")
    parser.add_argument("--bound", type=float, default=0.2, help="m/s; 0: no such rows")
    parser.add_argument("--rate", type=float, default=1.0, help="rad/s; 0: no such rows")
    parser.add_argument("--V", type=float, default=20.0, help="m/s")
    parser.add_argument("--tyres", choices=list(TYRES), default="dry")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/tyre_every_instant.json"))
    args = parser.parse_args(argv)
    try:
        checks.integer("--states", args.states, 1, 10**6)
        checks.in_range("--duration", args.duration, 0.0, 1e3, "s")
        checks.in_range("--bound", args.bound, 0.0, 10.0, "m/s", low_open=False)
        checks.in_range("--rate", args.rate, 0.0, 100.0, "rad/s", low_open=False)
        Params(V=args.V)
        for dt in args.dt:
            every_instant.checked_instants(dt, args.spacing, args.seed)
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    args.u_max = steering_limit(DEFAULT_DELTA_MAX)
    return args


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    started = time.perf_counter()
    rows = [row for dt in progress(args.dt, "dt") for row in tyre_every_instant.compare(args, dt)]
    print_table(
        rows,
        [
            ("dt (s)", lambda r: f"{r['dt']:g}"),
            ("filter", lambda r: r["filter"]),
            ("instants", lambda r: r["instants"] or "-"),
            ("bound", lambda r: f"{r['bound']:g}"),
            ("rate", lambda r: f"{r['rate']:g}" if r["rate"] else "-"),
            ("states", lambda r: r["states"]),
            ("min h", lambda r: f"{r['min_h']:+.2e}"),
            ("min B", lambda r: f"{r['min_b']:+.2e}"),
            ("min h, feasible", lambda r: f"{r['min_h_feasible']:+.2e}"),
            ("min B, feasible", lambda r: f"{r['min_b_feasible']:+.2e}"),
            ("feasible episodes", lambda r: f"{r['feasible_episodes']:.4f}"),
            ("active", lambda r: f"{r['active']:.3f}"),
            ("singular", lambda r: f"{r['singular']:.4f}"),
        ],
    )
    record = {"machine": machine(), "seconds": time.perf_counter() - started, "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out, json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out} in {record['seconds']:.0f} s")
    return rows


if __name__ == "__main__":
    main(parse_args())
