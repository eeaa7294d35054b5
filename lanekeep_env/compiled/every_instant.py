"""The every-instant filter (`lanekeep_env.model.every_instant`) of one car, compiled: on
model (3) on a straight road, with its disturbance bound, steering-rate box, ISSf term and
invariant set, for the fused evaluation (``agents.evaluation.fused``).

The numpy path broadcasts over the hold's instants; this loops over them, calling the same
elementwise functions at each (`every_instant.admissible`, `every_instant.narrowed`,
`rate_limit.command_box`, `issf.channel_slope`, `issf.term`, `issf.rise`,
`rate_invariant.set_barrier`), and takes the same maxima and minima, which are exact in any
order: the two send the same commands bit for bit (tested), except beside a tuned ISSf term
(`lam > 0`), whose exponential is numpy's own on the numpy path and the C library's here
(they differ in the last bit). What the filter fixes per design, `instants_array` lays out
in one array of numbers: a header (the slots below), then the rows of
`every_instant.Instants` over the instants.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.compiled import twins as twins  # registers what the kernel calls
from lanekeep_env.compiled.records import params_array, params_record
from lanekeep_env.compiled.threads import numba
from lanekeep_env.core.params import Params
from lanekeep_env.model import (
    dynamics,
    every_instant,
    hold_bounds,
    issf,
    rate_invariant,
    rate_limit,
    safety,
)
from lanekeep_env.model.barriers import BarrierValue, lane_cbf
from lanekeep_env.model.design import FilterDesign
from lanekeep_env.model.rate_invariant import set_barrier

# The header's slots.
COUNT, SHIFTS, BOUND, KEEP, LANE_MARGIN = 0, 1, 2, 3, 4
RATE, HAS_RATE = 5, 6  # the steering-rate limit, rad/s, and whether there is one
HAS_ISSF, EPSILON, LAM, CHANNEL = 7, 8, 9, 10  # the ISSf term, and its channel's component
HAS_SET, LEVEL, SET_CURVATURE = 11, 12, 13  # the invariant set's barrier c - z'Xz
FORM = 14  # the own barrier's Q (9, row by row) and q (3), for the ISSf slope
SET_FORM = 26  # the set's X (9, row by row)
HEADER = 35
ROWS = 13
"""Per instant: `Phi(tau_j)` and `Gamma(tau_j)` (7, `dynamics.ZohCoefficients`), the decay,
the own and the lane barrier's `u^2` coefficients, and the unit gust's response (3)."""


def instants_array(design: FilterDesign) -> NDArray[np.float64]:
    """The every-instant `design`'s numbers for `every_instant_step` (straight road)."""
    if design.instants is None or design.hold is None or design.preview is not None:
        raise ValueError("instants_array: an every-instant design for a straight road only")
    p, value, count = design.params, design.method.value, design.instants
    held = every_instant.instants(value, p, design.hold, count, design.u_max, design.gust)
    header = np.zeros(HEADER)
    bound = design.gust.bound
    header[[COUNT, SHIFTS, BOUND]] = count, 2 if bound else 1, bound
    header[[KEEP, LANE_MARGIN]] = held.own_margin + held.buffer, held.lane_margin
    header[[RATE, HAS_RATE]] = (design.rate, 1.0) if design.rate is not None else (0.0, 0.0)
    if design.issf is not None:
        robust = design.issf
        channel = issf.channel_index(robust.channel)
        header[[HAS_ISSF, EPSILON, LAM, CHANNEL]] = 1.0, robust.epsilon, robust.lam, channel
    form = hold_bounds.quadratic_form(value, p)
    header[FORM : FORM + 12] = np.concatenate([form.Q.ravel(), form.q])
    if design.kept_in is not None:
        kept = design.kept_in
        curvature = every_instant.set_curvature(kept, held)
        header[[HAS_SET, LEVEL, SET_CURVATURE]] = 1.0, kept.level, curvature
        header[SET_FORM : SET_FORM + 9] = kept.X.ravel()
    zoh = np.stack([np.asarray(c) for c in held.zoh])
    own, lane = held.own_curvature, held.lane_curvature
    rows = np.vstack([zoh, held.decay, own, lane, np.stack(np.broadcast_arrays(*held.gust))])
    return np.concatenate([header, rows.ravel()])


def every_instant_step(
    value: BarrierValue,
    s: Any,
    u_d: float,
    p: Any,
    data: Any,
    u_max: float,
    one_step: safety.Hold,
) -> tuple[Any, safety.FilterOutput]:
    """`(B(x_k), filter output)` of `every_instant.every_instant_command` for one state ``s``
    from the design's `instants_array` ``data``; ``one_step`` is the sampled filter's hold,
    the fallback where no command meets every condition."""
    b_now = value(s, p)
    low, high, feasible, end, m = _kept_at_instants(value, s, b_now, p, data)
    box_low: Any = -u_max
    box_high: Any = u_max
    if data[HAS_RATE] != 0.0:
        reach_low, reach_high = rate_limit.command_box(s[2], p, data[RATE])
        box_low, box_high = max(box_low, reach_low), min(box_high, reach_high)
    low, high = max(low, box_low), min(high, box_high)
    feasible = feasible and low <= high
    if data[HAS_SET] != 0.0:  # at the hold's end: the last instant's state and coefficients
        form = (data[SET_FORM : SET_FORM + 9].reshape(3, 3), data[LEVEL])
        decay = _row(data, int(data[COUNT]), 7, int(data[COUNT]) - 1)
        floor = rate_invariant.set_floor(set_barrier(s, form), decay, data[LEVEL])
        kept = every_instant.admissible(set_barrier, end, m, data[SET_CURVATURE], floor, form)
        low, high = every_instant.narrowed(low, high, *kept)
    u_saturated = min(max(u_d, -u_max), u_max)
    u = min(max(u_saturated, low), max(low, high))
    if not feasible:
        u = safety.sampled_filter_step(value, s, u_d, p, u_max, one_step, False)[1].u
    return b_now, safety.FilterOutput(u, u != u_saturated, not feasible)


def _kept_at_instants(value: BarrierValue, s: Any, b_now: Any, p: Any, data: Any) -> Any:
    """`(low, high, feasible, x(dt) at u = 0, its coefficients)`: the commands that keep the
    own barrier and the lane's above their floors at every instant, under both extremes of
    the disturbance (`every_instant._commands_kept`)."""
    count, keep = int(data[COUNT]), data[KEEP]
    term = 0.0
    if data[HAS_ISSF] != 0.0:
        Q, q = data[FORM : FORM + 9].reshape(3, 3), data[FORM + 9 : FORM + 12]
        slope = issf.channel_slope(Q, q, s, int(data[CHANNEL]))
        term = issf.term(slope, b_now, data[EPSILON], data[LAM])
    low, high, feasible = -math.inf, math.inf, True
    free, m = s, _coefficients(data, count, 0)
    for j in range(count):
        m = _coefficients(data, count, j)
        free = dynamics.advance_linear(m, s, 0.0)
        decay = _row(data, count, 7, j)
        rise = 0.0 if data[HAS_ISSF] == 0.0 else issf.rise(decay, p.gamma, term)
        floors = (keep + decay * (b_now - keep) + rise, data[LANE_MARGIN])
        for k in range(int(data[SHIFTS])):
            shift = data[BOUND] if k == 0 else -data[BOUND]
            g = (_row(data, count, 10, j), _row(data, count, 11, j), _row(data, count, 12, j))
            z = (free[0] + shift * g[0], free[1] + shift * g[1], free[2] + shift * g[2])
            own = every_instant.admissible(value, z, m, _row(data, count, 8, j), floors[0], p)
            lane = every_instant.admissible(lane_cbf, z, m, _row(data, count, 9, j), floors[1], p)
            low, high = max(low, own[0], lane[0]), min(high, own[1], lane[1])
            feasible = feasible and own[2] and lane[2]
    return low, high, feasible, free, m


def design_array(design: FilterDesign) -> NDArray[np.float64]:
    """The filter's `Params` (`records.params_array`) and its `instants_array`, end to end."""
    return np.concatenate([params_array(design.params), instants_array(design)])


PARAMS_SIZE = len(params_array(Params()))


def design_record(a: Any) -> Any:
    """`design_array` back into `(ParamsRecord, instants_array)` inside a kernel."""
    return params_record(a), a[PARAMS_SIZE:]


def _row(data: Any, count: int, row: int, j: int) -> float:
    return data[HEADER + row * count + j]


def _coefficients(data: Any, count: int, j: int) -> dynamics.ZohCoefficients:
    return dynamics.ZohCoefficients(
        _row(data, count, 0, j),
        _row(data, count, 1, j),
        _row(data, count, 2, j),
        _row(data, count, 3, j),
        _row(data, count, 4, j),
        _row(data, count, 5, j),
        _row(data, count, 6, j),
    )


if numba is not None:
    from numba.extending import register_jitable

    for _fn in (
        every_instant.admissible,
        every_instant.concave_interval,
        every_instant.narrowed,
        rate_limit.command_box,
        issf.channel_slope,
        issf.term,
        issf.rise,
        set_barrier,
        rate_invariant.set_floor,
    ):
        register_jitable(error_model="numpy")(_fn)
    for _own in (_row, _coefficients, _kept_at_instants, every_instant_step, design_record):
        register_jitable(error_model="numpy")(_own)
