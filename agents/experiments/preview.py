"""How low h goes inside the holds on a road with curvature jumps: today's sampled LCCBF beside
the every-instant LCCBF with a preview, from the same states, under worst-case commands."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.experiments.every_instant import CHECKS, PATTERNS, commands, instants_for
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, curved, hold_bounds, lane
from lanekeep_env.model.design import FilterDesign, LongPeriodWarning, design_filter
from lanekeep_env.model.gusts import NO_GUST
from lanekeep_env.model.preview import RoadBounds, previewed_curvature
from lanekeep_env.road import curvature, lane_within
from lanekeep_env.road.centerline import Road

ALONG = 80.0
"""m: a random start's arc length is uniform on `[0, ALONG]`, across both of curve-jump's jumps."""


def filter_set(
    p: Params, dt: float, count: int, u_max: float, rd: Road, start: str, args: Any
) -> dict[str, Any]:
    """``args.states`` states of S_lc ∩ S~ of the lane narrowed for ``rd``, each at an arc
    length (0, or uniform on `[0, ALONG]` for ``start="random"``), in which both filters start
    in their own sets: today's (its `h_lc` at the road's curvature there, `e - l kappa`, >= 0)
    and the every-instant filter's at every preview of ``args.preview`` (its previewed barrier
    and `h` above their margins: `hold_bounds.road_margins`); the first of three times as many
    drawn, with the fraction of the draws kept."""
    narrowed = lane_within(p, rd.max_curvature)
    rng = np.random.default_rng(args.seed)
    drawn = lane.sample_initial_states("lccbf", 3 * args.states, rng, narrowed, u_max)
    arcs = rng.uniform(0.0, ALONG, len(drawn)) if start == "random" else np.zeros(len(drawn))
    here = (drawn[:, 0], drawn[:, 1], drawn[:, 2] - narrowed.l * curvature(rd, arcs))
    inside = barriers.lccbf_value(here, narrowed) >= 0.0  # today's own set, at the arc
    for ahead in args.preview:
        bounds = RoadBounds(rd.max_curvature, rd.max_curvature_slope, p.V * ahead)
        own, lane_margin = hold_bounds.road_margins(
            barriers.lccbf_value, narrowed, dt, count, u_max, NO_GUST, bounds
        )
        reference = previewed_curvature(rd.s, rd.table, arcs, p.V * ahead)
        beyond = (drawn[:, 0], drawn[:, 1], drawn[:, 2] - narrowed.l * reference)
        inside &= barriers.lccbf_value(beyond, narrowed) >= own
        inside &= barriers.lane_cbf(drawn, narrowed) >= lane_margin
    kept = slice(0, args.states)
    return {
        "states": drawn[inside][kept],
        "arcs": arcs[inside][kept],
        "fraction": float(np.mean(inside)),
    }


def worst_inside_holds(
    design: FilterDesign,
    p: Params,
    rd: Road,
    starts: NDArray,
    arcs: NDArray,
    duration: float,
    seed: int,
) -> dict[str, Any]:
    """Min h_lc (at `e - l kappa`), min of the previewed barrier (at `e - l kappa_P`, the
    theorem's; None without a preview) and min h over `CHECKS` instants of every hold on the
    road's small-angle model, and what the filter did."""
    dt, u_max, n = float(design.hold), design.u_max, len(starts)  # type: ignore[arg-type]
    x, rng = np.tile(starts, (len(PATTERNS), 1)), np.random.default_rng(seed)
    s, own = np.tile(arcs, len(PATTERNS)), design.params
    distance = None if design.preview is None else design.preview * own.V
    worst = {"min_h_lc": math.inf, "min_b_p": math.inf, "min_h": math.inf}
    active = singular = steps = 0
    for k in range(max(1, round(duration / dt))):
        _, out = design.apply(x, commands(k, dt, u_max, rng, n), s, rd)
        active, singular = active + int(np.sum(out.active)), singular + int(np.sum(out.singular))
        for t in dt * np.arange(1, CHECKS + 1) / CHECKS:
            (y, psi, e), s_t = curved.propagate(x, s, out.u, p, float(t), "linear", rd)
            _lower(
                worst, "min_h_lc", barriers.lccbf_value((y, psi, e - p.l * curvature(rd, s_t)), own)
            )
            _lower(worst, "min_h", barriers.lane_cbf((y, psi, e), own))
            if distance is not None:
                reference = previewed_curvature(rd.s, rd.table, s_t, distance)
                _lower(worst, "min_b_p", barriers.lccbf_value((y, psi, e - p.l * reference), own))
        x, s, steps = np.stack([y, psi, e], axis=-1), np.asarray(s_t), steps + len(x)
    if distance is None:
        worst["min_b_p"] = None  # type: ignore[assignment]
    return {**worst, "active": active / steps, "singular": singular / steps}


def _lower(worst: dict[str, float], key: str, values: Any) -> None:
    worst[key] = min(worst[key], float(np.min(values)))


def compare(p: Params, rd: Road, dt: float, args: Any, u_max: float) -> list[dict[str, Any]]:
    """The rows of one period: today's filter and the every-instant one at each preview, from
    each kind of start (``args.starts``: at ``s = 0``, or at random arc lengths)."""
    count = instants_for(dt, args.spacing)
    rows = []
    for start in args.starts:
        drawn = filter_set(p, dt, count, u_max, rd, start, args)
        for preview in (None, *args.preview):
            with warnings.catch_warnings():  # beyond the period rule, on purpose: measured
                warnings.simplefilter("ignore", LongPeriodWarning)
                design = design_filter(
                    "lccbf",
                    p,
                    dt,
                    u_max,
                    road_curvature=rd.max_curvature,
                    instants=None if preview is None else count,
                    preview=preview,
                )
            row = worst_inside_holds(
                design, p, rd, drawn["states"], drawn["arcs"], args.duration, args.seed + 1
            )
            rows.append(
                {
                    "dt": dt,
                    "start": start,
                    "filter": "today" if preview is None else "every instant",
                    "instants": design.instants,
                    "preview": preview,
                    "states": len(drawn["states"]),
                    "set_fraction": drawn["fraction"],
                    **row,
                }
            )
    return rows
