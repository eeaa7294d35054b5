"""Compare the nominal controller (4) with each safety filter in the paper's scenario (Table I).

Runs every recorded initial state of ``lanekeep_env.core.scenario`` with no filter and with each of
the four filters, prints a table and writes it to ``--out`` as JSON.

    python scripts/compare.py [--dt 0.01] [--continuous] [--out results/compare.json]
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import LinearController
from agents.controllers.rollout import rollout
from agents.reporting.files import write_text_atomic
from agents.reporting.tables import print_table
from lanekeep_env.core.scenario import PAPER_STATES
from lanekeep_env.model.design import FILTER_CHOICES
from wrappers import FILTERS


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dt", type=float, default=0.01, help="control period (s)")
    parser.add_argument(
        "--continuous", action="store_true", help="use the paper's instantaneous filter (10)-(11)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/compare.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> list[dict[str, object]]:
    controller = LinearController()
    rows = []
    for scenario, state in PAPER_STATES.items():
        for name in FILTER_CHOICES:
            env = gym.make("LaneKeepLag-v0", dt=args.dt)
            if name != "none":
                env = FILTERS[name](env, sampled=not args.continuous)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # singularity is in the table
                traj = rollout(controller, env, state)
            rows.append(
                {
                    "scenario": scenario,
                    "state": list(state),
                    "filter": name,
                    "left_lane": traj.violated,
                    "min_h": float(traj.h.min()),
                    "max_delta_deg": float(np.abs(traj.steering_deg).max()),
                    "singular": traj.singular,
                    "duration_s": float(traj.times[-1]),
                }
            )
    print_table(rows, COLUMNS)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        args.out,
        json.dumps({"dt": args.dt, "sampled": not args.continuous, "rows": rows}, indent=2),
    )
    print(f"\nwrote {args.out}")
    return rows


COLUMNS = [
    ("scenario", lambda r: r["scenario"]),
    ("state [y_R, psi, e]", lambda r: "[" + ", ".join(f"{v:g}" for v in r["state"]) + "]"),
    ("filter", lambda r: r["filter"]),
    ("left lane?", lambda r: "YES" if r["left_lane"] else "no"),
    ("min h", lambda r: f"{r['min_h']:+.4f}"),
    ("max|delta| deg", lambda r: f"{r['max_delta_deg']:.2f}"),
    ("singular", lambda r: "YES" if r["singular"] else "no"),
]


if __name__ == "__main__":
    main(parse_args())
