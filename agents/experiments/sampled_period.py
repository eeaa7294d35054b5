"""The longest control period at which the sampled LCCBF filter keeps the car's box in its lane."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, lane
from lanekeep_env.model.design import design_filter

PERIODS = (0.01, 0.02, 0.025, 0.035, 0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.75, 1.0)
TOLERANCE = 1e-9
U_MAX = steering_limit(DEFAULT_DELTA_MAX)


def longest_periods(p: Params, args: argparse.Namespace) -> dict[str, Any]:
    """The longest period of `PERIODS` that keeps h >= 0, and that keeps the box in."""
    starts = lane.sample_initial_states(
        "lccbf", args.states, np.random.default_rng(args.seed), p, U_MAX
    )
    row: dict[str, Any] = {
        "xi": p.xi,
        "V": p.V,
        "guarantee_dt": None,
        "in_lane_dt": None,
        "first_failure_min_h": None,
    }
    for dt in PERIODS:
        min_h, min_margin = worst_case(starts, p, dt, args.between)
        if min_h >= -TOLERANCE and row["first_failure_min_h"] is None:
            row["guarantee_dt"] = dt
        elif row["first_failure_min_h"] is None:
            row["first_failure_min_h"] = f"{min_h:+.1e} at {dt:g} s"
        if min_margin < 0:
            break
        row["in_lane_dt"] = dt
    return row


def worst_case(starts: np.ndarray, p: Params, dt: float, between: int) -> tuple[float, float]:
    """The smallest h and corner margin, at and between updates, over the worst cases."""
    design = design_filter("lccbf", p, dt, U_MAX)
    n, rng = len(starts), np.random.default_rng(1)
    states = np.tile(starts, (5, 1))
    pattern = np.repeat(np.arange(5), n)  # +lock, -lock, bang-bang 0.2 s and 1 s, random
    half_periods = np.where(pattern == 2, max(1, round(0.2 / dt)), max(1, round(1.0 / dt)))
    min_h, min_margin = np.inf, np.inf
    for k in range(max(1, round(10.0 / dt))):
        bang_bang = U_MAX * (1 - 2 * ((k // half_periods) % 2))
        u_d = np.select(
            [pattern == 0, pattern == 1, pattern == 4],
            [U_MAX, -U_MAX, rng.uniform(-U_MAX, U_MAX, len(pattern))],
            bang_bang,
        )
        _, out = design.apply(states, u_d)
        for t in dt * np.arange(1, between + 1) / between:  # inside the hold, and its end
            inside = dynamics.step(states, out.u, p, float(t))
            min_h = min(min_h, float(np.min(barriers.lane_cbf(inside, p))))
            min_margin = min(min_margin, float(np.min(lane.lane_margin(inside, p))))
        states = inside
    return min_h, min_margin
