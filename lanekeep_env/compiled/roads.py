"""The road's lookups, the corner test and the vector filter on a curved road, compiled car
by car (each car on its own row of a batch road) on the threads `kernel_threads` allows: the
functions of `lanekeep_env.road` and `lanekeep_env.model`, the same numbers (tested)."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road
from lanekeep_env.compiled import twins as twins  # registers what the kernels call
from lanekeep_env.compiled.records import hold_arrays, params_array, params_record, zoh_record
from lanekeep_env.compiled.threads import CARS_PER_TASK, kernel_threads, numba, require_numba
from lanekeep_env.core import ops
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, corner_test, safety
from lanekeep_env.model.design import FilterDesign


def road_margin(state: Any, s: float, p: Params, rd: road.Road) -> float:
    """`lanekeep_env.model.curved.road_margin` for one car, compiled: a single env's step on a
    curved road spends most of its time there in numpy (the same numbers, to round-off)."""
    y, psi, _ = ops.unstack(state)
    params = p.derived("params array", params_array, p)
    return float(_road_margin_kernel()(y, psi, s, params, rd.s, rd.table))


@lru_cache(maxsize=1)
def _road_margin_kernel() -> Any:
    @require_numba().njit(error_model="numpy")
    def margin(y: float, psi: float, s: float, pa: Any, grid: Any, table: Any) -> float:
        return corner_test.road_margin_of((y, psi, 0.0), s, params_record(pa), grid, table)

    return margin


def batch_road_margin(states: Any, s: Any, p: Params, rd: road.Road) -> NDArray[np.float64]:
    """`lanekeep_env.model.curved.road_margin` for a batch, compiled and car by car on the
    threads `kernel_threads` allows; each car on its own row of a batch road."""
    y, psi = (np.asarray(c, dtype=np.float64) for c in ops.unstack(states)[:2])
    out = np.empty(len(y))
    numba.set_num_threads(kernel_threads(len(y)))
    tables = _tables(rd)
    _batch_margin_kernel()(
        np.ascontiguousarray(y),
        np.ascontiguousarray(psi),
        np.ascontiguousarray(s, dtype=np.float64),
        p.derived("params array", params_array, p),
        rd.s,
        tables,
        out,
    )
    return out


@lru_cache(maxsize=1)
def _batch_margin_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def margins(y: Any, psi: Any, s: Any, pa: Any, grid: Any, tables: Any, out: Any) -> None:
        n, last = len(y), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            p = params_record(pa)  # built inside: no named tuple crosses into a parallel region
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                table = tables[min(i, last)]
                out[i] = corner_test.road_margin_of((y[i], psi[i], 0.0), s[i], p, grid, table)

    return margins


def batch_hold_offset(rd: road.Road, s: Any, ds: float) -> tuple[NDArray[np.float64], ...]:
    """`lanekeep_env.road.hold_offset` for a batch, compiled car by car on the threads
    `kernel_threads` allows, each car on its own row of a batch road: bit for bit numpy's
    (tested; it is arithmetic alone), in a tenth of numpy's time for 10,000 cars."""
    s = np.ascontiguousarray(s, dtype=np.float64)
    dy, dpsi = np.empty(len(s)), np.empty(len(s))
    numba.set_num_threads(kernel_threads(len(s)))
    _batch_offset_kernel()(rd.s, _tables(rd), s, float(ds), dy, dpsi)
    return dy, dpsi


def batch_curvature(rd: road.Road, s: Any) -> NDArray[np.float64]:
    """`lanekeep_env.road.curvature` for a batch, compiled as `batch_hold_offset` is."""
    s = np.ascontiguousarray(s, dtype=np.float64)
    out = np.empty(len(s))
    numba.set_num_threads(kernel_threads(len(s)))
    _batch_curvature_kernel()(rd.s, _tables(rd), s, out)
    return out


def _tables(rd: road.Road) -> NDArray[np.float64]:
    """A road's tables as ``(rows, 4, n)``: one row for a single road, one a car for a batch."""
    return np.ascontiguousarray(rd.table.reshape(-1, 4, len(rd.s)))


@lru_cache(maxsize=1)
def _batch_offset_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def offsets(grid: Any, tables: Any, s: Any, ds: float, dy: Any, dpsi: Any) -> None:
        n, last = len(s), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                dy[i], dpsi[i] = road.hold_offset_of(grid, tables[min(i, last)], s[i], ds)

    return offsets


@lru_cache(maxsize=1)
def _batch_curvature_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def curvatures(grid: Any, tables: Any, s: Any, out: Any) -> None:
        n, last = len(s), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                out[i] = road.curvature_of(grid, tables[min(i, last)], s[i])

    return curvatures


def batch_road_filter(
    design: FilterDesign,
    states: NDArray[np.float64],
    s: NDArray[np.float64],
    rd: road.Road,
    u_d: NDArray[np.float64],
) -> tuple[NDArray[np.float64], safety.FilterOutput]:
    """``design.apply(states, u_d, s, rd)`` for a batch on a curved road, compiled car by car
    (each on its own row of a batch road) on the threads `kernel_threads` allows; the same
    numbers (tested). For a design of model (3) that knows the road (``feedforward`` ``"full"``
    or ``"curvature"``), without ``instants``."""
    n = len(states)
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    dt = design.hold or 1.0  # a continuous design's kernel does not read the hold
    zoh, curvature, decay = hold_arrays(design, dt)
    kernel = _road_filter_kernel(design.barrier, design.sampled, design.feedforward == "full")
    numba.set_num_threads(kernel_threads(n))
    kernel(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(s, dtype=np.float64),
        rd.s,
        _tables(rd),
        np.ascontiguousarray(u_d, dtype=np.float64),
        params_array(design.params),
        design.u_max,
        (zoh, curvature, decay, dt),
        (h, u, active, singular),
    )
    return h, safety.FilterOutput(u, active, singular)


@lru_cache(maxsize=16)
def _road_filter_kernel(barrier: str, sampled: bool, with_rate: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def run(  # numba types the arguments
        states: Any,
        s: Any,
        grid: Any,
        tables: Any,
        u_d: Any,
        pa: Any,
        u_max: float,
        hold: Any,
        out: Any,
    ) -> None:
        n, last = states.shape[0], tables.shape[0] - 1
        (zoh, curvature, decay, dt), (h, u, active, singular) = hold, out
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            # Built inside the loop: numba cannot hand a named tuple into a parallel region.
            p, held = params_record(pa), safety.Hold(zoh_record(zoh), curvature, decay)
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                z, table = (states[i, 0], states[i, 1], states[i, 2]), tables[min(i, last)]
                if sampled:
                    h[i], o = safety.sampled_on_road(
                        value, z, s[i], grid, table, u_d[i], p, u_max, held, dt, with_rate, True
                    )
                else:
                    h[i], o = safety.continuous_on_road(
                        with_lie, z, s[i], grid, table, u_d[i], p, u_max, with_rate
                    )
                u[i], active[i], singular[i] = o.u, o.active, o.singular

    return run
