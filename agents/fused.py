"""The fused evaluation path: every episode of a cell in one numba-compiled loop.

Nothing here restates the model or a filter. The pure functions of :mod:`lanekeep_env` are
compiled as they are: :func:`numba.extending.register_jitable` registers each for use in compiled
code, and the float branch of every helper in :mod:`lanekeep_env.ops` gets a compiled twin.
The loop is the numpy path's, one episode at a time: controller, filter, exact one-period
propagation of the linear model (3), and the same per-episode records.

It covers the scripted controllers ``linear``, ``limit`` and ``bangbang`` on the linear model;
:func:`agents.evaluation.evaluate` takes the numpy path for everything else.
"""

from __future__ import annotations

import dataclasses
import math
from collections import namedtuple
from functools import lru_cache
from typing import Any

import numpy as np

from lanekeep_env import barriers, dynamics, lane, ops, safety
from lanekeep_env.params import Params

try:
    import numba
    from numba.extending import overload, register_jitable
except ImportError:  # the `fast` extra is not installed
    numba = None

FUSED_CONTROLLERS = {"linear": 0, "limit": 1, "bangbang": 2}
PARAM_FIELDS = [f.name for f in dataclasses.fields(Params)]
ParamsRecord = namedtuple("ParamsRecord", [*PARAM_FIELDS, "lane_cbf_coefficients", "box_extent"])
""":class:`Params` as numba sees it: the fields and the two derived tuples the math reads."""


def supports(cell: Any) -> bool:
    """Whether the fused path can run this cell."""
    return (
        numba is not None
        and cell.model == "linear"
        and cell.task == "center"
        and cell.controller in FUSED_CONTROLLERS
    )


def _params_array(p: Params) -> np.ndarray:
    return np.array(
        [getattr(p, f) for f in PARAM_FIELDS] + [*p.lane_cbf_coefficients, *p.box_extent]
    )


if numba is not None:
    # The float branch of each helper of lanekeep_env.ops, for compiled code.
    overload(ops.unstack)(lambda state: lambda state: state)
    overload(ops.sin)(lambda x: lambda x: math.sin(x))
    overload(ops.sqrt)(lambda x: lambda x: math.sqrt(x))
    overload(ops.arctan)(lambda x: lambda x: math.atan(x))
    overload(ops.any_true)(lambda x: lambda x: bool(x))
    overload(ops.clip)(lambda x, low, high: lambda x, low, high: min(max(x, low), high))
    overload(ops.select)(lambda c, a, b: lambda c, a, b: a if c else b)

    for _fn in (
        barriers._lane_value, barriers._lane_terms, barriers._backstepping_gap,
        barriers.lane_cbf, barriers.predicted_state, barriers.cbf, barriers.lccbf,
        barriers.lccbf_value, barriers.bscbf, barriers.bscbf_value, barriers.hocbf,
        barriers.hocbf_value, dynamics.advance_linear, lane.lane_margin, safety.safety_filter,
        safety.nearest_feasible, safety._held, safety._quadratic_at, safety.sampled_filter_step,
    ):  # fmt: skip
        register_jitable(error_model="numpy")(_fn)  # no Python zero-division checks

    @numba.njit(cache=False)
    def _record(a):
        return ParamsRecord(
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13],
            (a[14], a[15], a[16], a[17]), (a[18], a[19], a[20]),
        )  # fmt: skip

    @numba.njit(cache=False)
    def _zoh(a):
        return dynamics.ZohCoefficients(a[0], a[1], a[2], a[3], a[4], a[5], a[6])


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
    steps = max(1, round(10.0 / cell.dt))
    _kernel(cell.filter, cell.sampled)(
        np.ascontiguousarray(states), _params_array(car), _params_array(flt),
        np.array(dynamics.zoh_coefficients(car, cell.dt)), np.array(held.zoh), held.curvature,
        held.decay, FUSED_CONTROLLERS[cell.controller], np.array(gains), U_MAX, cell.dt, steps,
        out_b, out_i, out_f,
    )  # fmt: skip
    return Records(
        out_b[:, 0], out_b[:, 1], out_i[:, 0], out_i[:, 1],
        out_f[:, 0], out_f[:, 1], out_f[:, 2], out_f[:, 3], out_f[:, 4], out_f[:, 5],
    )  # fmt: skip
