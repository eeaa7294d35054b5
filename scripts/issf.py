"""How far does the car stray under gusts whose bound the filter is not given? The every-instant
LCCBF with the tunable input-to-state-safe term (``issf_epsilon=``, ``issf_lambda=``;
docs/guarantees.md).

The env's gusts (a value drawn uniformly within ``±D`` on ``--channel``, held 1 s) at each
``--bound D``, never given to the filter; for each setting of ``--epsilon`` and ``--lam``,
``--episodes`` a group from S_lc ∩ S~: the nominal controller (4) and the adversarial commands
(full lock either way, bang-bang at 0.2 s and 1 s). Each row gives the episodes out, those with
a singular update, the least lane barrier h, and ``B*(D)``, the floor of h_lc that the
continuous-time theorem keeps for the model (3) car. Today's LCCBF under the same gusts is
``scripts/gusts.py``'s first row. Writes ``--out``.

    python scripts/issf.py [--epsilon 0.3 0.1 0.03] [--lam 0 20] [--bound 0.1 0.2 0.5 1.0]
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from agents.evaluation import Cell
from agents.experiments import gusts, issf
from agents.experiments.adversarial import check_episodes
from agents.experiments.every_instant import checked_instants
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from agents.reporting.tables import print_table, progress
from lanekeep_env.model.design import design_filter


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epsilon", nargs="+", type=float, default=[0.3, 0.1, 0.03])
    parser.add_argument("--lam", nargs="+", type=float, default=[0.0, 20.0])
    gusts.add_arguments(parser, "results/issf.json")
    args = parser.parse_args(argv)
    try:
        check_episodes(args.episodes)
        args.count = checked_instants(args.dt, args.spacing, args.seed)
        car = Cell(dt=args.dt).car()
        for bound in args.bound:
            Cell(disturbance=bound)
        for epsilon in args.epsilon:
            for lam in args.lam:  # each as the filter takes it
                design_filter(
                    "lccbf",
                    car.params,
                    car.dt,
                    car.u_max,
                    instants=args.count,
                    issf_epsilon=epsilon,
                    issf_lambda=lam,
                    disturbance_channel=args.channel,
                )
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    base = {"episodes": args.episodes, "seed": args.seed}
    grid = [(e, lam, b) for e in args.epsilon for lam in args.lam for b in args.bound]
    rows = [
        row
        for epsilon, lam, bound in progress(grid, "settings")
        for row in issf.setting_rows(epsilon, lam, bound, args.channel, args.dt, args.count, base)
    ]
    print_table(rows, issf.COLUMNS)
    fields = {"dt": args.dt, "instants": args.count, "episodes": args.episodes}
    return write_record(args.out, started, **fields, seed=args.seed, rows=rows)


if __name__ == "__main__":
    main(parse_args())
