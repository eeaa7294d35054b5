"""The fused evaluation path: every episode of a cell in one numba-compiled loop.

Nothing here restates the model or a filter: :mod:`lanekeep_env.compiled` registers the pure
functions of :mod:`lanekeep_env` with numba as they are. The loop is the numpy path's, one
episode at a time: controller, filter, exact one-period propagation of the linear model (3), and
the same per-episode records.

It covers the scripted controllers ``linear``, ``limit`` and ``bangbang`` on the linear model;
:func:`agents.evaluation.evaluate` takes the numpy path for everything else.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

from lanekeep_env import barriers, dynamics, lane, ops, safety
from lanekeep_env.compiled import _record, _zoh, numba, params_array
from lanekeep_env.env import DEFAULT_TIME_LIMIT
from lanekeep_env.params import Params

FUSED_CONTROLLERS = {"linear": 0, "limit": 1, "bangbang": 2}


def supports(cell: Any) -> bool:
    """Whether the fused path can run this cell."""
    return (
        numba is not None
        and cell.model == "linear"
        and cell.task == "center"
        and cell.controller in FUSED_CONTROLLERS
    )


@lru_cache(maxsize=16)
def _kernel(filter_name: str, sampled: bool) -> Any:
    """The compiled loop for one filter and update rule (compiled once per process)."""
    method = barriers.BARRIERS.get(filter_name)
    value = method.value if method else barriers.lane_cbf
    with_lie = method.with_lie if method else barriers.cbf
    filtered = method is not None

    @numba.njit(error_model="numpy")
    def command(kind, gains, k, s):
        if kind == 0:  # (4) on the float32 observation, sent as a float32 action, as in the env
            y, psi = np.float64(np.float32(s[0])), np.float64(np.float32(s[1]))
            return np.float64(np.float32(-gains[0] * y - gains[1] * psi))
        if kind == 1:
            return gains[0]
        return gains[0] if (k // int(gains[1])) % 2 == 0 else -gains[0]

    @numba.njit(error_model="numpy")
    def decide(s, u_d, pf, u_max, held):
        if not filtered:
            return ops.clip(u_d, -u_max, u_max), False, False
        if sampled:
            _, out = safety.sampled_filter_step(value, s, u_d, pf, u_max, held)
        else:
            out = safety.safety_filter(u_d, with_lie(s, pf), pf.gamma, u_max)
        return out.u, out.active, out.singular

    @numba.njit(parallel=True, error_model="numpy")
    def run(
        states,
        car,
        flt,
        zoh_car,
        zoh_flt,
        curvature,
        decay,
        kind,
        gains,
        u_max,
        dt,
        steps,
        out_b,
        out_i,
        out_f,
    ):
        for i in numba.prange(states.shape[0]):
            pc, pf, m = _record(car), _record(flt), _zoh(zoh_car)
            held = safety.Hold(_zoh(zoh_flt), curvature, decay)
            s = (states[i, 0], states[i, 1], states[i, 2])
            delta = math.degrees(math.atan(s[2]))
            min_h, max_d, sum_d, sum_rate, sum_y = barriers.lane_cbf(s, pc), 0.0, 0.0, 0.0, 0.0
            violated, singular, active, k = False, False, 0, 0
            while k < steps and not violated:
                u, on, sing = decide(s, command(kind, gains, k, s), pf, u_max, held)
                s = dynamics.advance_linear(m, s, u)
                k += 1
                h = barriers.lane_cbf(s, pc)
                violated = h < 0 and lane.lane_margin(s, pc) < 0  # h >= 0 keeps the box in (ERRATA)
                new_delta = math.degrees(math.atan(s[2]))
                max_d = max(max_d, abs(new_delta))
                sum_d += abs(new_delta)
                sum_rate += abs(new_delta - delta) / dt
                delta, min_h = new_delta, min(min_h, h)
                sum_y += abs(s[0])
                singular |= sing
                active += on
            out_b[i, 0], out_b[i, 1] = violated, singular
            out_i[i, 0], out_i[i, 1] = k, active
            out_f[i, 0], out_f[i, 1], out_f[i, 2], out_f[i, 3] = max_d, sum_d, sum_rate, min_h
            out_f[i, 4], out_f[i, 5] = abs(s[0]), sum_y

    return run


def run(cell: Any, states: np.ndarray) -> Any:
    """The cell's episodes from ``states``, as :class:`agents.evaluation.Records`."""
    from agents.evaluation import BANG_BANG_HALF_PERIOD, U_MAX, Records, _Car
    from wrappers.vector import FILTERS

    if not supports(cell):
        raise ValueError(
            f"the fused path does not run {cell}: needs numba, the linear model and "
            f"a controller in {sorted(FUSED_CONTROLLERS)}"
        )
    car = Params(xi=cell.xi, V=cell.V)
    design = None
    if cell.filter != "none":
        design = FILTERS[cell.filter].single.design_for(
            _Car(car, cell.dt), cell.sampled, cell.filter_kwargs()
        )
    flt = design.params if design else car
    method = barriers.BARRIERS.get(cell.filter)
    held = safety.hold(method.value if method else barriers.lane_cbf, flt, cell.dt)
    gains = {
        "linear": (Params.P_y, Params.P_psi),
        "limit": (U_MAX, 0.0),
        "bangbang": (U_MAX, float(max(1, round(BANG_BANG_HALF_PERIOD / cell.dt)))),
    }[cell.controller]
    n = len(states)
    out_b, out_i, out_f = np.zeros((n, 2), bool), np.zeros((n, 2), np.int64), np.zeros((n, 6))
    steps = max(
        1, round(DEFAULT_TIME_LIMIT / cell.dt)
    )  # the env's truncation, as in the numpy path
    _kernel(cell.filter, cell.sampled)(
        np.ascontiguousarray(states), params_array(car), params_array(flt),
        np.array(dynamics.zoh_coefficients(car, cell.dt)), np.array(held.zoh), held.curvature,
        held.decay, FUSED_CONTROLLERS[cell.controller], np.array(gains), U_MAX, cell.dt, steps,
        out_b, out_i, out_f,
    )  # fmt: skip
    return Records(
        out_b[:, 0], out_b[:, 1], out_i[:, 0], out_i[:, 1],
        out_f[:, 0], out_f[:, 1], out_f[:, 2], out_f[:, 3], out_f[:, 4], out_f[:, 5],
    )  # fmt: skip
