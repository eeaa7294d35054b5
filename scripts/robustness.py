"""A robustness map: how often each filter lets a car that is not its model leave the lane.

The filters keep their design model, (3) with Table I's car and the car's speed; the car departs
from it along one axis at a time (the rest at Table I, V = 10 m/s, dt = 0.01 s):

* `lag`: the filter assumes `xi_filter` = 0.5 to 2 times the car's lag of 0.3 s;
* `speed`: V from 5 to 30 m/s (the filter knows V; a range of operation, not a mismatch);
* `dynamic`: the dynamic single-track model at 10, 20 and 30 m/s, dry and wet tyres;
* `rate`: a steering-rate limit of 2, 1 and 0.5 rad/s;
* `disturbance`: gusts of lateral velocity (the drift a crosswind would cause), a value in
  `[-A, A]` m/s held for 1 s, A = 0.1, 0.2, 0.5;
* `noise`: Gaussian observation noise, sigma = 0.02, 0.05, 0.1 m on y_R and a tenth of it
  (rad, 1) on psi and e; the filters read the noisy state.

Every setting runs `--episodes` episodes of 10 s from states of S_lc ∩ S~ under the nominal
controller (4) (`linear`) and as many under four adversarial commands (`adversarial`: full
lock either way and bang-bang every 0.2 s and 1 s, a quarter each), for no filter, CBF, LCCBF,
BSCBF and HOCBF. Where LCCBF lets a car out, the map tries `--margins` in turn until no episode
of either group leaves the lane, and reports each group's smallest margin with its price: the
nominal controller's tracking error (mean |y_R|), filter activity and steering, against LCCBF
without a margin from the same starts. With a margin, episodes start in S_lc ∩ S~ of the lane
narrowed by it (the filter's own set). Where no margin is enough, the search runs again at the
gain `--stiff-gamma`.

    python scripts/robustness.py [--episodes 10000] [--axes lag speed dynamic rate ...]
        [--margins 0.05 0.1 ... 0.7] [--out results/robustness.json]
    python scripts/robustness.py --markdown docs/results/robustness.json  # docs/robustness.md's
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agents.evaluation import Cell
from agents.experiments import robustness
from agents.experiments.adversarial import check_episodes
from agents.experiments.robustness import AXES, FILTERS, MARGINS
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file, rendered, saved_record
from agents.reporting.tables import print_table
from lanekeep_env.core import checks


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10_000, help="per setting and group")
    parser.add_argument("--axes", nargs="+", default=list(AXES), choices=list(AXES))
    parser.add_argument("--filters", nargs="+", default=list(FILTERS), choices=FILTERS)
    parser.add_argument(
        "--margins",
        nargs="+",
        type=float,
        default=list(MARGINS),
        help="margins (m) tried in turn for LCCBF",
    )
    parser.add_argument(
        "--stiff-gamma",
        type=float,
        default=10.0,
        help="where no margin helps LCCBF, search again at this gain (1/s); 0: do not",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("results/robustness.json"))
    parser.add_argument(
        "--markdown", type=Path, help="print a saved map as the table of docs/robustness.md"
    )
    args = parser.parse_args(argv)
    try:
        check_episodes(args.episodes)
        args.margins = sorted(
            {checks.in_range("--margins", m, 0.0, 0.85, "m") for m in args.margins}
        )
        Cell(episodes=args.episodes, seed=args.seed)
        if args.stiff_gamma != 0:  # 0: no second search; else the gain as a cell takes it
            try:
                Cell(gamma=args.stiff_gamma)
            except (TypeError, ValueError) as error:
                raise ValueError(f"--stiff-gamma {args.stiff_gamma}: {error}") from None
        if args.markdown is not None:
            what = "a map saved by this script"
            args.record = saved_record(args.markdown, "--markdown", ("rows", "episodes"), what)
            args.text = rendered(
                args.record,
                lambda r: robustness.markdown(r["rows"], r["episodes"]),
                "--markdown",
                args.markdown,
                what,
            )
        if args.markdown is None:
            check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.markdown:
        print(args.text)
        return args.record
    started = time.perf_counter()
    search = robustness.Search(
        args.episodes, args.seed, tuple(args.filters), tuple(args.margins), args.stiff_gamma
    )
    rows = robustness.run_map(search, args.axes)
    print_table(
        [r for r in rows if r.get("group") == "adversarial"],
        robustness.COLUMNS,
        title="episodes out of the lane, adversarial commands",
    )
    return write_record(args.out, started, episodes=args.episodes, seed=args.seed, rows=rows)


if __name__ == "__main__":
    main(parse_args())
