"""The robustness map's rate and gust axes, and curve-jump, with the remedies beside today's LCCBF.

The settings, starts and controller groups of ``scripts/robustness.py`` (the car at Table I,
V = 10 m/s, dt = 0.01 s; ``--episodes`` from S_lc ∩ S~ under the nominal controller (4) and as
many under the adversarial commands): on the `rate` axis (2, 1, 0.5 rad/s) today's LCCBF and the
every-instant LCCBF given the car's limit (``steer_rate_max=``); on the `disturbance` axis
(gusts of 0.1, 0.2, 0.5 m/s) today's LCCBF, the every-instant LCCBF given the gusts' bound
(``disturbance_bound=``) and the one with the input-to-state-safe term (``issf_epsilon=0.1``,
not given the bound); and on a road axis the map does not have, ``curve-jump`` at dt = 0.01 and
0.05 s, today's LCCBF and the every-instant LCCBF that previews the road 0.3 s ahead
(``preview=``). All start in S_lc ∩ S~, as the map's rows do, not in a remedy's own smaller set
(docs/guarantees.md measures them from there). Writes ``--out`` and prints the table of
docs/robustness.md.

    python scripts/remedies.py [--episodes 10000] [--axes rate disturbance curve-jump]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents.evaluation import Cell
from agents.experiments import remedies
from agents.experiments.adversarial import check_episodes
from agents.experiments.robustness import Search
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file
from agents.reporting.tables import progress


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10000, help="a group's episodes")
    parser.add_argument(
        "--axes", nargs="+", default=list(remedies.REMEDIES), choices=list(remedies.REMEDIES)
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/remedies.json"))
    args = parser.parse_args(argv)
    try:
        check_episodes(args.episodes)
        Cell(episodes=args.episodes, seed=args.seed)
        check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    started = time.perf_counter()
    search = Search(args.episodes, args.seed, ("lccbf",), (), 0.0)
    rows = [row for axis in progress(args.axes, "axes") for row in remedies.axis_rows(axis, search)]
    print(remedies.markdown(rows))
    return write_record(args.out, started, episodes=args.episodes, seed=args.seed, rows=rows)


if __name__ == "__main__":
    main(parse_args())
