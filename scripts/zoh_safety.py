"""How well Theorem 2 survives a zero-order hold: LCCBF, continuous (10)-(11) against sampled.

A grid of evaluation cells (``agents.evaluation``): from ``--states`` initial states drawn
uniformly from S_lc ∩ S~ (Table I), the LCCBF-filtered car is driven for 10 s by worst-case
nominal commands (constant full lock either way, and bang-bang switching every 0.2 s and 1 s)
at each control period, with the paper's instantaneous filter and with the sampled one.
Reports the smallest lane CBF h at any update and how many episodes left the lane.

    python scripts/zoh_safety.py [--states 2000] [--seed 0] [--out results/zoh_safety.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.experiments.adversarial import ADVERSARIAL, run_cell
from agents.reporting.files import write_text_atomic
from agents.reporting.tables import print_table, progress
from lanekeep_env.core.params import Params
from lanekeep_env.model import dynamics

PERIODS = (0.01, 0.02, 0.05, 0.1)


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--xi", type=float, default=Params.xi, help="the car's and filter's lag")
    parser.add_argument("--periods", nargs="+", type=float, default=list(PERIODS))
    parser.add_argument(
        "--model",
        default="linear",
        choices=dynamics.MODELS,
        help="the car's model; the filter always predicts with the linear model (3)",
    )
    parser.add_argument("--out", type=Path, default=Path("results/zoh_safety.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    grid = [(dt, sampled) for dt in args.periods for sampled in (False, True)]
    rows = [row(dt, sampled, args) for dt, sampled in progress(grid, "periods")]
    print_table(
        rows,
        [
            ("dt (s)", lambda r: f"{r['dt']:g}"),
            ("filter", lambda r: r["filter"]),
            ("min h", lambda r: f"{r['min_h']:+.2e}"),
            ("singular", lambda r: r["singular"]),
            ("left the lane", lambda r: f"{r['episodes_out_of_lane']}/{r['episodes']}"),
        ],
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {"xi": args.xi, "model": args.model, "seed": args.seed, "rows": rows}
    write_text_atomic(args.out, json.dumps(record, indent=2))
    print(f"wrote {args.out}")
    return rows


def row(dt: float, sampled: bool, args: argparse.Namespace) -> dict[str, Any]:
    """The worst cases at one period and update rule, as one row."""
    summaries = []
    for controller in ADVERSARIAL:
        cell = evaluation.Cell(
            controller=controller,
            filter="lccbf",
            xi=args.xi,
            dt=dt,
            init_set="lccbf",
            episodes=args.states,
            seed=args.seed,
            sampled=sampled,
            model=args.model,
        )
        summaries.append(run_cell(cell))
    return {
        "dt": dt,
        "filter": "sampled" if sampled else "continuous",
        "min_h": min(s["min_h"] for s in summaries),
        "singular": sum(round(s["singular_rate"] * s["episodes"]) for s in summaries),
        "episodes_out_of_lane": sum(s["violations"] for s in summaries),
        "episodes": sum(s["episodes"] for s in summaries),
    }


if __name__ == "__main__":
    main(parse_args())
