"""The filters designed on the tyre model, on the dynamic car: measured beside today's.

The parts, rows in the one JSON record `--out` (`sets` beside them):

* `dynamic`: the robustness map's dynamic axis (10, 20 and 30 m/s, dry and wet tyres) at each
  `--dt`, for CBF, LCCBF, BSCBF and HOCBF designed on model (3) and for LCCBF and BSCBF
  designed on the tyre model (`lanekeep_env.model.tyre_lane`), all sampled. Each runs
  `--episodes` episodes of 10 s under the nominal controller (4) (`linear`) and as many under the
  four adversarial commands (full lock either way, bang-bang every 0.2 s and 1 s, a quarter
  each), from the tyre-model LCCBF's S_lc ∩ S~ of the car. Rows give the episodes out of the
  lane and the lowest value of each filter's own barrier at an update.
* `every_instant`: the same axis for the tyre-model LCCBF with ``instants=`` (the
  every-instant filter of `lanekeep_env.model.linear_every_instant`, instants 2 ms apart),
  the same groups and starts.
* `remedies`: the robustness map's gust (0.1 to 1 m/s) and rate (2 to 0.5 rad/s) axes on the
  dynamic car at 20 m/s, dry: the tyre-model LCCBF of today beside the every-instant one given
  the gusts' bound (with its buffer c_D), with the input-to-state-safe term (not given the
  bound) or given the car's rate, the same groups and starts; today's and the bound-given one
  also from the latter's robust set (both barriers above c_D). Rows add the lowest barrier at
  an update up to each episode's first singular one: for the bound and the rate, what the
  every-instant theorem covers.
* `mismatch`: the tyre-model LCCBF designed for dry tyres on a wet car (and the reverse), for
  10 m/s on a car at 12 m/s and for 20 on 24; from the design's own set, then with margins
  (0.02 to 0.7 m) in turn until no episode leaves the lane.
* `cost`: the nominal and the random controller under the kinematic LCCBF on the kinematic car
  and under the tyre-model LCCBF on the dynamic car (dry), from the same starts: steering, rate,
  filter activity and tracking error.
* `sets`: the (y_R, psi) sections at e = -0.1, 0 and 0.1 (chassis in steady cornering) of
  the tyre model's S~ and S_lc ∩ S~, model (3)'s S_lc ∩ S~ and the states whose corners are in
  the lane, at 20 m/s dry, for `scripts/tyre_filters_figure.py`.

    python scripts/tyre_filters.py [--episodes 10000] [--dt 0.01 0.05]
        [--parts dynamic every_instant remedies mismatch cost sets]
        [--workers 1] [--out results/tyre_filters.json]
    python scripts/tyre_filters.py --markdown docs/results/tyre_filters.json  # the docs' tables
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from agents.evaluation import Cell
from agents.experiments import tyre_filters, tyre_parts, tyre_tables
from agents.experiments.adversarial import check_episodes
from agents.reporting.benchmarks import write_record
from agents.reporting.files import check_out_file, rendered, saved_record
from lanekeep_env.core import checks

PARTS = ("dynamic", "every_instant", "remedies", "mismatch", "cost", "sets")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10_000, help="per setting and group")
    parser.add_argument("--dt", nargs="+", type=float, default=[0.01, 0.05])
    parser.add_argument("--parts", nargs="+", default=list(PARTS), choices=PARTS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1, help="processes, one per --dt at most")
    parser.add_argument("--out", type=Path, default=Path("results/tyre_filters.json"))
    parser.add_argument("--markdown", type=Path, help="print a saved record as the docs' tables")
    args = parser.parse_args(argv)
    try:
        check_episodes(args.episodes)
        checks.integer("--workers", args.workers, 1, 64)
        Cell(episodes=args.episodes, seed=args.seed)
        args.dt = [checks.in_range("--dt", dt, 1e-4, 1.0, "s", low_open=False) for dt in args.dt]
        if args.markdown is not None:
            what = "a record saved by this script"
            args.record = saved_record(args.markdown, "--markdown", ("rows", "episodes"), what)
            args.text = rendered(
                args.record, tyre_tables.markdown, "--markdown", args.markdown, what
            )
        else:
            check_out_file(args.out)
    except (TypeError, ValueError) as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.markdown:
        print(args.text)
        return args.record
    started = time.perf_counter()
    runs = [tyre_filters.Run(args.episodes, args.seed, dt) for dt in args.dt]
    parts = [part for part in tyre_parts.PART_ROWS if part in args.parts]  # once each, in order
    if args.workers == 1 or len(runs) == 1:
        at_each = [tyre_parts.part_rows(parts, run) for run in runs]
    else:  # a process per period: the same rows, in the same order
        with ProcessPoolExecutor(min(args.workers, len(runs))) as pool:
            at_each = list(pool.map(tyre_parts.part_rows, [parts] * len(runs), runs))
    rows = [row for rows_at in at_each for row in rows_at]
    sets = tyre_tables.set_sections() if "sets" in args.parts else None
    if rows:
        print(tyre_tables.markdown({"rows": rows, "episodes": args.episodes}))
    return write_record(
        args.out, started, episodes=args.episodes, seed=args.seed, rows=rows, sets=sets
    )


if __name__ == "__main__":
    main(parse_args())
