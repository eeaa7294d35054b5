"""What compiled code reads of the numpy side's values, as arrays of numbers, and the
compiled functions that rebuild those values from them inside a kernel."""

from __future__ import annotations

from dataclasses import fields
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.compiled.threads import numba, require_numba
from lanekeep_env.core.params import Params, ParamsRecord
from lanekeep_env.model import dynamics, safety
from lanekeep_env.model.design import FilterDesign
from lanekeep_env.plant import motion

PARAM_FIELDS = [f.name for f in fields(Params)]


def params_array(p: Params) -> NDArray[np.float64]:
    """``p`` flattened for compiled code, which rebuilds a `ParamsRecord` from it."""
    return np.array(
        [getattr(p, f) for f in PARAM_FIELDS] + [*p.lane_cbf_coefficients, *p.box_extent]
    )


def zoh_array(p: Params, dt: float) -> NDArray[np.float64]:
    """`lanekeep_env.model.dynamics.zoh_coefficients` flattened, for `zoh_record`."""
    return np.array(dynamics.zoh_coefficients(p, dt))


def hold_arrays(design: FilterDesign, dt: float) -> tuple[NDArray[np.float64], float, float]:
    """The sampled filter's `Hold` flattened: (zoh, curvature,
    decay). A continuous design gets the hold of ``dt``, which its kernel does not read."""
    held = safety.hold(design.method.value, design.params, design.hold or dt)
    return np.array(held.zoh), held.curvature, held.decay


MOTION_SCALARS = 8
"""How many numbers `motion_arrays` gives a car beside its matrices (callers append theirs)."""


def motion_arrays(fm: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A shared car's `lanekeep_env.plant.motion.FlatMotion` as two arrays for compiled code:
    its matrices end to end, and its numbers (`motion_from_arrays` rebuilds it)."""
    scalars = [fm.xi, fm.V, fm.rate or 0.0, fm.substeps, fm.h, fm.decay, fm.period_decay, fm.ramp]
    return (
        np.concatenate([fm.Phi, fm.Gamma, fm.hold_state, fm.hold_inputs]),
        np.array(scalars, dtype=np.float64),
    )


@lru_cache(maxsize=8)
def motion_from_arrays(size: int) -> Any:
    """The compiled inverse of `motion_arrays` for a car of ``size`` states: a `FlatMotion`
    whose matrices are tuples of numbers, held in registers through a vector loop (read from
    an array, LLVM must allow for the loop's stores to other arrays)."""
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple  # an intrinsic: typed by numba, not by its Python signature
    body = size - 1
    lengths = (size * size, 2 * size, body * body, 3 * body)
    ends = np.cumsum((0, *lengths)).tolist()
    a, b, c, d, e = ends
    n_phi, n_gamma, n_state, n_inputs = lengths

    @require_numba().njit(inline="always", error_model="numpy")
    def motion_of(coefficients: Any, scalars: Any) -> Any:
        return motion.FlatMotion(
            tupled(coefficients[a:b], n_phi),
            tupled(coefficients[b:c], n_gamma),
            tupled(coefficients[c:d], n_state),
            tupled(coefficients[d:e], n_inputs),
            scalars[0],
            scalars[1],
            scalars[2],
            False,
            int(scalars[3]),
            scalars[4],
            scalars[5],
            scalars[6],
            scalars[7],
        )

    return motion_of


def params_record(a: Any) -> Any:
    """`params_array` back into a `ParamsRecord` (compiled where numba is installed)."""
    return ParamsRecord(  # type: ignore[call-arg]
        a[0],
        a[1],
        a[2],
        a[3],
        a[4],
        a[5],
        a[6],
        a[7],
        a[8],
        a[9],
        a[10],
        a[11],
        a[12],
        a[13],
        (a[14], a[15], a[16], a[17]),
        (a[18], a[19], a[20]),
    )


def zoh_record(a: Any) -> Any:
    """`zoh_array` back into `ZohCoefficients`."""
    return dynamics.ZohCoefficients(a[0], a[1], a[2], a[3], a[4], a[5], a[6])


if numba is not None:  # inside compiled code
    params_record = numba.njit(params_record)
    zoh_record = numba.njit(zoh_record)
