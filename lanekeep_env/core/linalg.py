"""Linear algebra numpy lacks: the matrix exponential, and the exact zero-order hold of a linear
system built on it (used by the dynamic car and by the general lag compensation alike); and
matrix-vector products written componentwise, each sum in one fixed order, so that Python
floats, numpy columns and compiled code (`lanekeep_env.compiled` writes them out) give the same
numbers bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def discretise(A: Array, B: Array, dt: float) -> tuple[Array, Array]:
    """The exact zero-order hold of ``(A, B)`` over ``dt``: ``z+ = Phi z + Gamma w`` with the
    inputs ``w`` held, from the exponential of ``[[A, B], [0, 0]] dt``."""
    n, k = B.shape[-2:]
    augmented = np.zeros((*A.shape[:-2], n + k, n + k))
    augmented[..., :n, :n], augmented[..., :n, n:] = A * dt, B * dt
    exponential = expm(augmented)
    return exponential[..., :n, :n], exponential[..., :n, n:]


TAYLOR_TERMS = 18
"""Terms of the Taylor series after scaling to a norm of at most 1/2: the remainder is below
``0.5**19 / 19!``, far under float64's resolution."""


def expm(M: Array) -> Array:
    """The matrix exponential of ``M`` ``(..., n, n)`` by scaling and squaring of its Taylor
    series, batched over the leading axes (numpy has none; scipy is only a test dependency)."""
    norm = np.max(np.sum(np.abs(M), axis=-2), axis=-1)  # the 1-norm of each matrix
    squarings = int(max(0, np.ceil(np.log2(max(float(np.max(norm, initial=0.0)), 1e-300) / 0.5))))
    scaled = M / 2.0**squarings
    term = np.broadcast_to(np.eye(M.shape[-1]), M.shape).copy()
    total = term.copy()
    for k in range(1, TAYLOR_TERMS + 1):
        term = term @ scaled / k
        total += term
    for _ in range(squarings):
        total = total @ total
    return total


def affine(M: Any, z: tuple[Any, ...], B: Any, w: tuple[Any, ...]) -> tuple[Any, ...]:
    """``M z + B w`` for flat ``M`` ``(n x n)`` and ``B`` ``(n x len(w))``, each row summed
    in one fixed order, so that numpy, floats and compiled code agree bit for bit."""
    return tuple(row_dot(M, i, z) + row_dot(B, i, w) for i in range(len(z)))


def row_dot(M: Any, i: int, z: tuple[Any, ...]) -> Any:
    """Row ``i`` of the flat matrix ``M`` (``len(z)`` columns) times ``z``, left to right."""
    n = len(z)
    total = M[i * n] * z[0]
    for k in range(1, n):
        total = total + M[i * n + k] * z[k]
    return total


def dot(a: tuple[Any, ...], b: tuple[Any, ...]) -> Any:
    """``a . b``, left to right (`row_dot` of a one-row matrix)."""
    return row_dot(a, 0, b)
