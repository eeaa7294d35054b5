"""A car's period compiled: `lanekeep_env.plant.motion`'s own functions, car by car, for a
vector env (`batch_period`), a single env (`single_period`) and the fused loops (`period_rule`,
`vector_period_rule`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.compiled import twins as twins  # registers what the kernels call
from lanekeep_env.compiled.records import motion_arrays, motion_from_arrays
from lanekeep_env.compiled.threads import require_numba
from lanekeep_env.plant import motion


def batch_period(z: Any, u: Any, d: Any, m: Any, dt: float, fm: Any = None) -> NDArray[np.float64]:
    """`lanekeep_env.plant.motion.propagate` compiled: car by car through
    `lanekeep_env.plant.motion.one_period`, the same numbers (tested); a motion per car, or the
    kinematic model, stays in numpy."""
    if m.per_car or m.Phi is None:
        return motion.propagate(z, u, d, m, dt, fm)
    fm = motion.flat_motion(m, dt) if fm is None else fm
    out = np.empty(z.shape)
    _period_kernel(z.shape[1], fm.rate is not None)(
        np.ascontiguousarray(z, dtype=np.float64),
        np.ascontiguousarray(u, dtype=np.float64),
        np.ascontiguousarray(d, dtype=np.float64),
        *motion_arrays(fm),
        out,
    )
    return out


@lru_cache(maxsize=8)
def _period_kernel(size: int, rated: bool) -> Any:
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple
    motion_of = motion_from_arrays(size)

    period = period_rule(rated)

    @require_numba().njit(error_model="numpy")
    def periods(z: Any, u: Any, d: Any, coefficients: Any, scalars: Any, out: Any) -> None:
        fm = motion_of(coefficients, scalars)
        for i in range(z.shape[0]):
            after = period(fm, tupled(z[i], size), u[i], d[i])
            for k in range(size):
                out[i, k] = after[k]

    return periods


def single_period(fm: Any) -> Callable[[tuple[float, ...], float, float], tuple[float, ...]]:
    """`lanekeep_env.plant.motion.one_period` of one car of the shared motion ``fm`` (a
    `FlatMotion` of a linear car), compiled: the single env's period in about 1 us instead of
    6 (floats), the same numbers as the vector env's `batch_period` (tested)."""
    coefficients, scalars = motion_arrays(fm)
    kernel = _single_period_kernel(math.isqrt(len(fm.Phi)), fm.rate is not None)
    return lambda z, u, d: kernel(coefficients, scalars, z, u, d)


@lru_cache(maxsize=8)
def _single_period_kernel(size: int, rated: bool) -> Any:
    motion_of, period = motion_from_arrays(size), period_rule(rated)

    @require_numba().njit(error_model="numpy")
    def one(coefficients: Any, scalars: Any, z: Any, u: float, d: float) -> Any:
        return period(motion_of(coefficients, scalars), z, u, d)

    return one


@lru_cache(maxsize=2)
def period_rule(rated: bool) -> Any:
    """One car's period in compiled code: with a rate limit, `motion.one_period` (the substeps
    where the limit binds; the limit's rate is 0.0 there, not None, so the choice is made here),
    else the exact period."""
    if rated:
        return motion.one_period
    jit = require_numba().njit(inline="always", error_model="numpy")
    return jit(lambda fm, z, u, d: motion.exact_period(fm, motion.steered(z, u, fm.xi), u, d))


@lru_cache(maxsize=8)
def vector_period_rule(substeps: int) -> Any:
    """One car's period in a vector loop: with a rate limit (its ``substeps`` a period, 0 for
    none), `motion.either_period`, which has no branch on the car, else the exact period."""
    if not substeps:
        return period_rule(False)
    jit = require_numba().njit(inline="always", error_model="numpy")
    return jit(_either_period_written_out(substeps))


def _either_period_written_out(substeps: int) -> Any:
    """`lanekeep_env.plant.motion.either_period` with its loop over the substeps written out:
    straight-line code that LLVM vectorises across cars (a loop of ten substeps it did not
    unroll, and a loop inside kept the loop over the cars scalar)."""
    steps = "".join("    moved = motion.substep(fm, moved, u, d)\n" for _ in range(substeps))
    source = (
        "def either(fm: Any, z: Any, u: Any, d: Any) -> Any:\n"
        "    z = motion.steered(z, u, fm.xi)\n"
        "    moved = z\n"
        f"{steps}"
        "    exact = motion.exact_period(fm, z, u, d)\n"
        "    return motion.picked(motion.binds(fm, z[2], u), moved, exact)\n"
    )
    namespace: dict[str, Any] = {"motion": motion, "Any": Any}
    exec(source, namespace)  # our own template: names only
    return namespace["either"]
