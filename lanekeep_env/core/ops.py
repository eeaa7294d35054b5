"""Elementwise helpers that keep Python floats as floats and numpy arrays as arrays.

The math of the package is written once over the state components ``y, psi, e``. A single state
is unpacked into Python floats, which makes one env step a few microseconds; a batch is unpacked
into ``(N,)`` arrays, which makes the same code a vectorised numpy computation.
"""

from __future__ import annotations

import math
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import ArrayLike, NDArray

Scalar: TypeAlias = "float | NDArray[np.float64]"
"""A Python float, or an ``(N,)`` float64 array: one car or a batch."""
Flag: TypeAlias = "bool | NDArray[np.bool_]"
"""A bool, or an ``(N,)`` boolean array."""
Components: TypeAlias = "tuple[Scalar, Scalar, Scalar]"
"""``(y_R, psi, e)`` unstacked: floats for one state, arrays for a batch."""
State: TypeAlias = "ArrayLike | Components"
"""A state ``(3,)``, a batch ``(N, 3)``, or either already unstacked."""


def unstack(state: State) -> Components:
    """``(y_R, psi, e)`` of a state ``(3,)`` as floats, or of a batch ``(N, 3)`` as arrays.

    A tuple is taken to be unstacked already, so that a caller evaluating several functions at
    one state unstacks it once.
    """
    if type(state) is tuple:
        return state  # the tuple type is the caller's promise
    if isinstance(state, np.ndarray):
        if state.ndim == 1:
            y, psi, e = state.tolist()
            return y, psi, e
        state = state.astype(np.float64, copy=False)
        return state[..., 0], state[..., 1], state[..., 2]
    y, psi, e = (float(v) for v in state)  # type: ignore[arg-type, union-attr]  # 3 numbers
    return y, psi, e


def stack(y: Scalar, psi: Scalar, e: Scalar) -> NDArray[np.float64]:
    """The inverse of `unstack`: a float64 array ``(3,)`` or ``(N, 3)``."""
    if isinstance(y, np.ndarray):
        return np.stack(np.broadcast_arrays(y, psi, e), axis=-1)
    return np.array([y, psi, e])


def is_batch(x: Scalar) -> bool:
    return isinstance(x, np.ndarray)


# These run several times per env step, so they test the type inline rather than via is_batch.


def absolute(x: Scalar) -> Scalar:
    """``abs(x)``: a type checker joins ``abs`` of a float-or-array to ``object``."""
    return abs(x)  # type: ignore[return-value]


def sin(x: Scalar) -> Scalar:
    return np.sin(x) if isinstance(x, np.ndarray) else math.sin(x)


def cos(x: Scalar) -> Scalar:
    return np.cos(x) if isinstance(x, np.ndarray) else math.cos(x)


def tan(x: Scalar) -> Scalar:
    return np.tan(x) if isinstance(x, np.ndarray) else math.tan(x)


def arctan(x: Scalar) -> Scalar:
    return np.arctan(x) if isinstance(x, np.ndarray) else math.atan(x)


def sign(x: Scalar) -> Scalar:
    """-1, 0 or 1 as ``np.sign``: a float for a float."""
    if isinstance(x, np.ndarray):
        return np.sign(x)
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


def sqrt(x: Scalar) -> Scalar:
    return np.sqrt(x) if isinstance(x, np.ndarray) else math.sqrt(x)


def copysign(x: Scalar, sign_of: Scalar) -> Scalar:
    """``|x|`` with the sign of ``sign_of``."""
    if isinstance(x, np.ndarray) or isinstance(sign_of, np.ndarray):
        return np.copysign(x, sign_of)
    return math.copysign(x, sign_of)


def any_true(x: Flag) -> bool:
    return bool(x.any()) if isinstance(x, np.ndarray) else bool(x)


def short_of(x: Scalar, limit: Scalar) -> Flag:
    """``x < limit``, and True where ``x`` is NaN: a comparison that decides safety must never
    pass a NaN as safe, and ``NaN < limit`` is False."""
    if isinstance(x, np.ndarray) or isinstance(limit, np.ndarray):
        return ~(np.asarray(x) >= limit)
    return not x >= limit


def maximum(x: Scalar, y: Scalar) -> Scalar:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return np.maximum(x, y)
    return x if x >= y else y


def minimum(x: Scalar, y: Scalar) -> Scalar:
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return np.minimum(x, y)
    return x if x <= y else y


def select(condition: Flag, if_true: Any, if_false: Any) -> Any:
    """``np.where`` for arrays, a conditional expression for scalars."""
    if isinstance(condition, np.ndarray):
        return np.where(condition, if_true, if_false)
    return if_true if condition else if_false


def clip(x: Scalar, low: Scalar, high: Scalar) -> Scalar:
    """``np.clip`` for arrays (bounds may be arrays too), ``min(max())`` for scalars."""
    if isinstance(x, np.ndarray) or isinstance(low, np.ndarray):
        return np.clip(x, low, high)
    return low if x < low else high if x > high else x  # cheaper than min(max())
