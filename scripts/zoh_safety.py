"""How well Theorem 2 survives a zero-order hold: LCCBF, continuous (10)-(11) against sampled.

From ``--states`` initial states drawn uniformly from S_lc ∩ S~ (Table I), the filtered car is
driven for 10 s by worst-case nominal commands (constant full lock either way, and bang-bang at
several periods) at each control period. Reports the smallest lane CBF h and the smallest
corner margin seen at any update, and how many episodes left the lane.

    python scripts/zoh_safety.py [--states 2000] [--seed 0] [--out results/zoh_safety.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from lanekeep_env import barriers, dynamics, lane, ops, safety
from lanekeep_env.params import Params

PERIODS = (0.01, 0.02, 0.05, 0.1)
U_MAX = 1.0  # tan(45 deg), the env's default steering limit
HORIZON = 10.0


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--xi", type=float, default=Params.xi, help="the car's and the filter's lag"
    )
    parser.add_argument("--out", type=Path, default=Path("results/zoh_safety.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> list[dict[str, object]]:
    p = Params(xi=args.xi)
    starts = lane.sample_initial_states(
        "lccbf", args.states, np.random.default_rng(args.seed), p, U_MAX
    )
    rows = []
    print(f"{'dt':>5} {'filter':>10} {'min h':>10} {'min margin (m)':>15} {'left lane':>10}")
    for dt in PERIODS:
        for sampled in (False, True):
            min_h, min_margin = worst_case(starts, p, dt if sampled else None, dt)
            row = {
                "dt": dt,
                "filter": "sampled" if sampled else "continuous",
                "min_h": float(min_h.min()),
                "min_margin": float(min_margin.min()),
                "episodes_out_of_lane": int((min_margin < 0).sum()),
                "episodes": 4 * len(starts),
            }
            rows.append(row)
            print(
                f"{dt:5.2f} {row['filter']:>10} {row['min_h']:+10.2e} {row['min_margin']:+15.4f} "
                f"{row['episodes_out_of_lane']:>5}/{row['episodes']}"
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"xi": args.xi, "seed": args.seed, "rows": rows}, indent=2))
    return rows


def worst_case(
    starts: np.ndarray, p: Params, hold: float | None, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per episode, the smallest h and margin under four worst-case nominal command patterns."""
    n = len(starts)
    states = ops.unstack(np.tile(starts, (4, 1)))
    pattern = np.repeat(np.arange(4), n)  # +lock, -lock, bang-bang 0.2 s, bang-bang 1 s
    min_h = np.full(4 * n, np.inf)
    min_margin = np.full(4 * n, np.inf)
    for k in range(round(HORIZON / dt)):
        t = k * dt
        flip = np.where(pattern == 2, np.floor(t / 0.2), np.floor(t / 1.0)) % 2
        u_d = np.where(pattern == 0, U_MAX, np.where(pattern == 1, -U_MAX, U_MAX * (1 - 2 * flip)))
        _, out = safety.filter_command(barriers.BARRIERS["lccbf"], states, u_d, p, U_MAX, hold)
        states = dynamics.propagate(states, out.u, p, dt)
        min_h = np.minimum(min_h, barriers.lane_cbf(states, p))
        min_margin = np.minimum(min_margin, lane.lane_margin(states, p))
    return min_h, min_margin


if __name__ == "__main__":
    main(parse_args())
