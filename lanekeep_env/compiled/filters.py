"""The filters of model (3) on a straight road, compiled: `batch_filter` for a vector
wrapper's cars (a loop with no branch on the car, which vectorises) and `single_filter_of` for
a filter wrapper's one car; `lanekeep_env.model.safety`'s functions, the same numbers (tested)."""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.compiled import twins as twins  # registers what the kernels call
from lanekeep_env.compiled.records import hold_arrays, params_array, params_record, zoh_record
from lanekeep_env.compiled.threads import CARS_PER_TASK, kernel_threads, numba, require_numba
from lanekeep_env.model import barriers, safety
from lanekeep_env.model.design import FilterDesign


@lru_cache(maxsize=16)
def _batch_kernel(barrier: str, sampled: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie

    @numba.njit(error_model="numpy")
    def cars(  # numba types the arguments
        lo: int,
        hi: int,
        states: Any,
        u_d: Any,
        p: Any,
        u_max: float,
        held: Any,
        h: Any,
        u: Any,
        active: Any,
        singular: Any,
    ) -> None:
        for i in range(lo, hi):  # no branch on the car: this loop vectorises
            s = (states[i, 0], states[i, 1], states[i, 2])
            if sampled:
                h[i], out = safety.sampled_filter_step(value, s, u_d[i], p, u_max, held, False)
            else:
                b = with_lie(s, p)
                h[i], out = b.h, safety.safety_filter(u_d[i], b, p.gamma, u_max)
            u[i], active[i], singular[i] = out.u, out.active, out.singular

    @numba.njit(parallel=True, error_model="numpy")
    def run(  # numba types the arguments
        states: Any,
        u_d: Any,
        pa: Any,
        u_max: float,
        zoh: Any,
        curvature: float,
        decay: float,
        h: Any,
        u: Any,
        active: Any,
        singular: Any,
    ) -> None:
        n = states.shape[0]
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            # Built inside the loop: numba cannot hand a named tuple into a parallel region.
            p, held = params_record(pa), safety.Hold(zoh_record(zoh), curvature, decay)
            lo = task * CARS_PER_TASK
            hi = min(n, lo + CARS_PER_TASK)
            cars(lo, hi, states, u_d, p, u_max, held, h, u, active, singular)

    return run


def single_filter(
    design: FilterDesign, state: Any, u_d: float
) -> tuple[float, safety.FilterOutput]:
    """``design.apply(state, u_d)`` for one car on a straight road, compiled: the same
    numbers as the Python floats (tested), a few microseconds fewer a step."""
    return single_filter_of(design)(state, u_d)


def single_filter_of(
    design: FilterDesign,
) -> Callable[[Any, float], tuple[float, safety.FilterOutput]]:
    """`single_filter` bound to ``design``, its arrays and compiled kernel looked up once:
    what a filter wrapper calls each step (the lookups cost as much as the kernel)."""
    arrays = _single_arrays(design)
    kernel, u_max = _single_kernel(design.barrier, design.sampled), design.u_max

    def run(state: Any, u_d: float) -> tuple[float, safety.FilterOutput]:
        y, psi, e = state.tolist()
        h, u, active, singular = kernel(y, psi, e, u_d, u_max, *arrays)
        return h, tuple.__new__(safety.FilterOutput, (u, active, singular))

    return run


def _single_arrays(design: FilterDesign) -> tuple[Any, ...]:
    return (params_array(design.params), *hold_arrays(design, 1.0))


@lru_cache(maxsize=16)
def _single_kernel(barrier: str, sampled: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie

    @require_numba().njit(error_model="numpy")
    def one(
        y: float,
        psi: float,
        e: float,
        u_d: float,
        u_max: float,
        pa: Any,
        zoh: Any,
        curvature: float,
        decay: float,
    ) -> Any:
        p, s = params_record(pa), (y, psi, e)
        if sampled:
            held = safety.Hold(zoh_record(zoh), curvature, decay)  # one car: the shortcut pays
            h, out = safety.sampled_filter_step(value, s, u_d, p, u_max, held, True)
        else:
            b = with_lie(s, p)
            h, out = b.h, safety.safety_filter(u_d, b, p.gamma, u_max)
        return h, out.u, out.active, out.singular

    return one


def batch_filter(
    design: FilterDesign, states: NDArray[np.float64], u_d: NDArray[np.float64]
) -> tuple[NDArray[np.float64], safety.FilterOutput]:
    """``design.apply(states, u_d)`` for a batch, compiled; the same numbers, faster."""
    n = len(states)
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    zoh, curvature, decay = hold_arrays(design, 1.0)
    kernel = _batch_kernel(design.barrier, design.sampled)
    numba.set_num_threads(kernel_threads(n))
    kernel(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(u_d, dtype=np.float64),
        params_array(design.params),
        design.u_max,
        zoh,
        curvature,
        decay,
        h,
        u,
        active,
        singular,
    )
    return h, safety.FilterOutput(u, active, singular)
