"""The pure functions of :mod:`lanekeep_env`, compiled by numba as they are (the ``fast`` extra).

Nothing here restates the math. :func:`numba.extending.register_jitable` registers each pure
function for use in compiled code, and the float branch of every helper of
:mod:`lanekeep_env.ops` gets a compiled twin; compiled code then calls the very functions the
numpy paths call, one car at a time. :func:`batch_filter` is the filter of a vector wrapper as
such a loop over the cars, in parallel; ``agents.fused`` builds the fused evaluation on the same
registrations. Without numba, ``numba`` is None and callers keep to numpy.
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

PARAM_FIELDS = [f.name for f in dataclasses.fields(Params)]
ParamsRecord = namedtuple("ParamsRecord", [*PARAM_FIELDS, "lane_cbf_coefficients", "box_extent"])
""":class:`Params` as numba sees it: the fields and the two derived tuples the math reads."""


def params_array(p: Params) -> np.ndarray:
    """``p`` flattened for compiled code, which rebuilds a :data:`ParamsRecord` from it."""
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

    @numba.njit
    def _record(a):
        return ParamsRecord(
            a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13],
            (a[14], a[15], a[16], a[17]), (a[18], a[19], a[20]),
        )  # fmt: skip

    @numba.njit
    def _zoh(a):
        return dynamics.ZohCoefficients(a[0], a[1], a[2], a[3], a[4], a[5], a[6])


@lru_cache(maxsize=16)
def _batch_kernel(name: str, sampled: bool) -> Any:
    method = barriers.BARRIERS[name]
    value, with_lie = method.value, method.with_lie

    @numba.njit(parallel=True, error_model="numpy")
    def run(states, u_d, pa, u_max, zoh, curvature, decay, h, u, active, singular):
        for i in numba.prange(states.shape[0]):
            p = _record(pa)
            s = (states[i, 0], states[i, 1], states[i, 2])
            if sampled:
                held = safety.Hold(_zoh(zoh), curvature, decay)
                h[i], out = safety.sampled_filter_step(value, s, u_d[i], p, u_max, held)
            else:
                b = with_lie(s, p)
                h[i], out = b.h, safety.safety_filter(u_d[i], b, p.gamma, u_max)
            u[i], active[i], singular[i] = out.u, out.active, out.singular

    return run


def batch_filter(
    design: Any, states: np.ndarray, u_d: np.ndarray
) -> tuple[np.ndarray, safety.FilterOutput]:
    """``design.apply(states, u_d)`` for a batch, compiled; the same numbers, faster."""
    name = next(k for k, m in barriers.BARRIERS.items() if m is design.method)
    p = design.params
    held = safety.hold(design.method.value, p, design.hold) if design.sampled else None
    n = len(states)
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    _batch_kernel(name, design.sampled)(
        np.ascontiguousarray(states, dtype=np.float64), np.ascontiguousarray(u_d, dtype=np.float64),
        params_array(p), design.u_max, np.array(held.zoh if held else [0.0] * 7),
        held.curvature if held else 0.0, held.decay if held else 0.0, h, u, active, singular,
    )  # fmt: skip
    return h, safety.FilterOutput(u, active, singular)
