"""How low h_lc and h go inside the holds, under the one-step sampled LCCBF and the every-instant
one, from the same states of the every-instant filter's set, under worst-case commands."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation import Cell
from lanekeep_env.core import checks
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, every_instant, lane
from lanekeep_env.model.design import FilterDesign, LongPeriodWarning, design_filter
from lanekeep_env.model.every_instant import MAX_INSTANTS

PATTERNS = ("+lock", "-lock", "bang-bang 0.2 s", "bang-bang 1 s", "random")
CHECKS = 64
"""Instants inside each hold at which h_lc and h are checked (the hold's end included)."""


HOLD_COLUMNS = [
    ("states", lambda r: r["states"]),
    ("min h_lc", lambda r: f"{r['min_h_lc']:+.2e}"),
    ("min h", lambda r: f"{r['min_h']:+.2e}"),
    ("active", lambda r: f"{r['active']:.3f}"),
    ("singular", lambda r: f"{r['singular']:.4f}"),
]
"""The columns of a row of `worst_inside_holds`, for the scripts' tables."""


def instants_for(dt: float, spacing: float) -> int:
    """The every-instant filter's count at period ``dt``: instants at most ``spacing`` s apart."""
    return max(1, math.ceil(dt / spacing - 1e-9))


def checked_instants(dt: float, spacing: float, seed: int = 0) -> int:
    """`instants_for(dt, spacing)`, with `dt` checked as a cell takes it, `spacing` in
    `(0, dt]` and the count in `[1, MAX_INSTANTS]`: a ValueError naming the flags."""
    Cell(dt=dt, seed=seed)
    checks.in_range("--spacing", spacing, 0.0, dt, "s")
    count = instants_for(dt, spacing)
    return checks.integer("--dt / --spacing (the instants a hold)", count, 1, MAX_INSTANTS)


def filter_set(p: Params, dt: float, count: int, u_max: float, n: int, seed: int) -> dict:
    """``n`` states of the every-instant filter's set (`h_lc` and `h` above their margins),
    the first of ``3 n`` drawn from S_lc ∩ S~, with the fraction of the draws in it and the
    margins."""
    drawn = lane.sample_initial_states("lccbf", 3 * n, np.random.default_rng(seed), p, u_max)
    held = every_instant.instants(barriers.lccbf_value, p, dt, count, u_max)
    inside = (barriers.lccbf_value(drawn, p) >= held.own_margin) & (
        barriers.lane_cbf(drawn, p) >= held.lane_margin
    )
    return {
        "states": drawn[inside][:n],
        "fraction": float(np.mean(inside)),
        "margins": (held.own_margin, held.lane_margin),
    }


def commands(k: int, dt: float, u_max: float, rng: np.random.Generator, n: int) -> NDArray:
    """Step ``k``'s nominal commands for ``n`` starts under each of `PATTERNS`, stacked."""
    lock = np.full(n, 1.5 * u_max)
    fast = 1.5 * u_max * (-1.0) ** (k // max(1, round(0.2 / dt)))
    slow = 1.5 * u_max * (-1.0) ** (k // max(1, round(1.0 / dt)))
    return np.concatenate(
        [lock, -lock, np.full(n, fast), np.full(n, slow), rng.uniform(-1.5, 1.5, n) * u_max]
    )


def worst_inside_holds(
    design: FilterDesign, p: Params, starts: NDArray, duration: float, seed: int
) -> dict[str, Any]:
    """Min h_lc and min h over `CHECKS` instants of every hold, and what the filter did."""
    dt, u_max, n = float(design.hold), design.u_max, len(starts)  # type: ignore[arg-type]
    x, rng = np.tile(starts, (len(PATTERNS), 1)), np.random.default_rng(seed)
    worst = {"min_h_lc": math.inf, "min_h": math.inf}
    active = singular = steps = 0
    for k in range(max(1, round(duration / dt))):
        _, out = design.apply(x, commands(k, dt, u_max, rng, n))
        active, singular = active + int(np.sum(out.active)), singular + int(np.sum(out.singular))
        for t in dt * np.arange(1, CHECKS + 1) / CHECKS:
            inside = dynamics.step(x, out.u, p, float(t))
            worst["min_h_lc"] = min(
                worst["min_h_lc"], float(np.min(barriers.lccbf_value(inside, p)))
            )
            worst["min_h"] = min(worst["min_h"], float(np.min(barriers.lane_cbf(inside, p))))
        x, steps = inside, steps + len(x)
    return {**worst, "active": active / steps, "singular": singular / steps}


def compare(p: Params, dt: float, args: Any, u_max: float) -> list[dict[str, Any]]:
    """The rows of one period: the one-step filter and the every-instant one, same states."""
    count = instants_for(dt, args.spacing)
    drawn = filter_set(p, dt, count, u_max, args.states, args.seed)
    starts = drawn["states"]
    d = p.lane_cbf_coefficients[3]  # the barriers' largest value: what the margins are of
    rows = []
    for instants in (None, count):
        with warnings.catch_warnings():  # beyond the period rule, on purpose: it is measured
            warnings.simplefilter("ignore", LongPeriodWarning)
            design = design_filter("lccbf", p, dt, u_max, instants=instants)
        row = worst_inside_holds(design, p, starts, args.duration, args.seed + 1)
        margins = drawn["margins"] if instants else (0.0, 0.0)
        rows.append(
            {
                "dt": dt,
                "filter": "every instant" if instants else "one step",
                "instants": instants,
                "states": len(starts),
                "set_fraction": drawn["fraction"] if instants else 1.0,
                "margin_h_lc": margins[0] / d,
                "margin_h": margins[1] / d,
                **row,
            }
        )
    return rows
