"""The filters designed on the tyre model (`lanekeep_env.model.linear_filter`), compiled: for
a vector env's cars (`batch_quadratic_filter`) and for the fused evaluation, which rebuilds a
filter's `FlatFilter` from one array inside its loop (`quadratic_array`, `quadratic_record`).
The math is `lanekeep_env.model.linear_filter`'s own, componentwise, so the numbers are numpy's
bit for bit (tested)."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.compiled import threads
from lanekeep_env.compiled import twins as twins  # registers what the kernels call
from lanekeep_env.model import linear_filter
from lanekeep_env.model.linear_filter import FlatFilter, QuadraticFilter
from lanekeep_env.model.safety import FilterOutput


def quadratic_array(f: FlatFilter) -> NDArray[np.float64]:
    """A tyre-model filter's `FlatFilter` end to end, for compiled code (`quadratic_record`)."""
    numbers = [*f.H, *f.H2, *f.g, f.c, *f.Phi, *f.w, f.v, f.a2, f.decay, *f.M, *f.N, *f.zero]
    return np.array([*numbers, f.gamma, f.u_max], dtype=np.float64)


@lru_cache(maxsize=4)
def quadratic_record(n: int) -> Any:
    """The compiled inverse of `quadratic_array` for ``n`` components: a `FlatFilter` of
    tuples of numbers, as `lanekeep_env.compiled.records.motion_from_arrays` builds a motion."""
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple  # an intrinsic: typed by numba, not by its Python signature
    square = n * n
    ends = np.cumsum((0, square, square, n, 1, square, n, 1, 1, 1, square, n, n, 1, 1)).tolist()
    h, h2, g, c, phi, w, v, a2, decay, m, nn, zero, gamma, u_max, _ = ends

    @threads.require_numba().njit(inline="always", error_model="numpy")
    def record(a: Any) -> Any:
        return FlatFilter(
            tupled(a[h:h2], square),
            tupled(a[h2:g], square),
            tupled(a[g:c], n),
            a[c],
            tupled(a[phi:w], square),
            tupled(a[w:v], n),
            a[v],
            a[a2],
            a[decay],
            tupled(a[m:nn], square),
            tupled(a[nn:zero], n),
            tupled(a[zero:gamma], n),
            a[gamma],
            a[u_max],
        )

    return record


def batch_quadratic_filter(
    qf: QuadraticFilter, states: NDArray[np.float64], u_d: NDArray[np.float64]
) -> tuple[NDArray[np.float64], FilterOutput]:
    """``qf.apply(states, u_d)`` for a batch ``(N, n)``, compiled car by car on the threads
    `lanekeep_env.compiled.threads.kernel_threads` allows."""
    n, size = states.shape
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    threads.numba.set_num_threads(threads.kernel_threads(n))
    _batch_kernel(size, qf.dt is not None)(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(u_d, dtype=np.float64),
        quadratic_array(qf.flat),
        h,
        u,
        active,
        singular,
    )
    return h, FilterOutput(u, active, singular)


@lru_cache(maxsize=8)
def _batch_kernel(size: int, sampled: bool) -> Any:
    numba = threads.require_numba()
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple
    record_of = quadratic_record(size)
    per_task = threads.CARS_PER_TASK

    @numba.njit(parallel=True, error_model="numpy")
    def cars(states: Any, u_d: Any, a: Any, h: Any, u: Any, active: Any, singular: Any) -> None:
        n = len(u_d)
        for task in numba.prange((n + per_task - 1) // per_task):
            f = record_of(a)  # built inside: no named tuple crosses into a parallel region
            for i in range(task * per_task, min(n, (task + 1) * per_task)):
                z = tupled(states[i], size)
                if sampled:
                    h[i], out = linear_filter.sampled_step(f, z, u_d[i], True)
                else:
                    h[i], out = linear_filter.continuous_step(f, z, u_d[i])
                u[i], active[i], singular[i] = out.u, out.active, out.singular

    return cars
