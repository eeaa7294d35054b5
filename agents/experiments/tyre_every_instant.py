"""How low the tyre model's barriers go inside the holds, under the one-step tyre-model LCCBF and
the every-instant one (`lanekeep_env.model.linear_every_instant`), from the same states of the
filter's set, under worst-case commands, on the filter's own linear model."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.experiments.every_instant import CHECKS, PATTERNS, commands, instants_for
from lanekeep_env.core.linalg import discretise
from lanekeep_env.core.params import Params
from lanekeep_env.model import tyre_lane
from lanekeep_env.model.design import FilterDesign, LongPeriodWarning, design_filter
from lanekeep_env.model.vehicle import TYRES, Tyres

ROW_KEYS = ("dt", "filter", "instants", "bound", "rate")
"""What names a row, beside its measurements."""


def own_set(p: Params, tyres: Tyres, u_max: float, n: int, seed: int) -> NDArray[np.float64]:
    """``n`` states ``(y_R, psi, e, v, r)`` of the tyre LCCBF's set ``S_lc ∩ S~`` (every one of
    them the every-instant filter serves: it asks no margin at the update), the chassis in
    steady cornering, drawn uniformly in `tyre_lane.sampling_box`."""
    rng, box = np.random.default_rng(seed), tyre_lane.sampling_box(p, tyres, u_max)
    kept: list[NDArray[np.float64]] = []
    while sum(len(k) for k in kept) < n:
        drawn = rng.uniform(-box, box, (10 * n, 3))
        kept.append(drawn[tyre_lane.in_own_set("lccbf", drawn, p, tyres, u_max)])
    return tyre_lane.with_steady_chassis(np.concatenate(kept)[:n], p, tyres)


def worst_inside_holds(
    design: FilterDesign, starts: NDArray[np.float64], duration: float, seed: int
) -> dict[str, Any]:
    """Min h and min B over `CHECKS` instants of every hold (the hold's end included) on the
    filter's own linear model, each of `PATTERNS` from every start, the disturbance (where the
    design is given a bound) drawn at either end of it for each hold; and what the filter did."""
    if design.tyres is None or design.linear is None:
        raise ValueError("worst_inside_holds measures a filter designed on the tyre model")
    f, lane = design.linear, tyre_lane.lane_cbf_of(design.params, design.tyres, design.u_max)
    instants = design.linear_instants
    dt, u_max, n = float(design.hold), design.u_max, len(starts)  # type: ignore[arg-type]
    bound = 0.0 if instants is None else instants.bound
    column = np.zeros(5) if instants is None else instants.disturbance
    inputs = np.column_stack([f.N, column])
    holds = [discretise(f.M, inputs, dt * k / CHECKS) for k in range(1, CHECKS + 1)]
    z, rng = np.tile(starts, (len(PATTERNS), 1)), np.random.default_rng(seed)
    worst = dict.fromkeys(("min_h", "min_b", "min_h_feasible", "min_b_feasible"), math.inf)
    active = singular = steps = 0
    feasible = np.ones(len(z), dtype=bool)  # the episodes feasible at every update so far
    for k in range(max(1, round(duration / dt))):
        _, out = design.apply(z, commands(k, dt, u_max, rng, n))
        active, singular = active + int(np.sum(out.active)), singular + int(np.sum(out.singular))
        feasible &= ~out.singular
        gust = rng.choice([-bound, bound], len(z))
        for Phi, Gamma in holds:
            inside = z @ Phi.T + np.outer(out.u, Gamma[:, 0]) + np.outer(gust, Gamma[:, 1])
            h = lane.barrier.value(inside[:, list(tyre_lane.CHASSIS)])
            b = np.asarray(f.value(inside))
            for name, values in (("h", h), ("b", b)):
                worst[f"min_{name}"] = min(worst[f"min_{name}"], float(np.min(values)))
                kept = float(np.min(values[feasible], initial=math.inf))
                worst[f"min_{name}_feasible"] = min(worst[f"min_{name}_feasible"], kept)
        z, steps = inside, steps + len(z)
    shares = {"active": active / steps, "singular": singular / steps}
    return {**worst, **shares, "feasible_episodes": float(np.mean(feasible))}


def compare(args: Any, dt: float) -> list[dict[str, Any]]:
    """The rows of one period: the one-step filter and the every-instant one, the same starts;
    at ``args.bound`` and ``args.rate`` (where given) the every-instant one with each."""
    p, tyres, u_max = Params(V=args.V), TYRES[args.tyres], args.u_max
    count = instants_for(dt, args.spacing)
    starts = own_set(p, tyres, u_max, args.states, args.seed)
    settings: list[tuple[int | None, float, float | None]] = [(None, 0.0, None), (count, 0.0, None)]
    if args.bound:
        settings.append((count, args.bound, None))
    if args.rate:
        settings.append((count, 0.0, args.rate))
    rows = []
    for instants, bound, rate in settings:
        with warnings.catch_warnings():  # beyond the period rule, on purpose: it is measured
            warnings.simplefilter("ignore", LongPeriodWarning)
            design = design_filter(
                "lccbf",
                p,
                dt,
                u_max,
                tyres=args.tyres,
                instants=instants,
                disturbance_bound=bound,
                steer_rate_max=rate,
            )
        row = worst_inside_holds(design, starts, args.duration, args.seed + 1)
        name = "every instant" if instants else "one step"
        rows.append(
            {
                "dt": dt,
                "filter": name,
                "instants": instants,
                "bound": bound,
                "rate": rate,
                "states": len(starts),
                **row,
            }
        )
    return rows
