"""Lag compensation for any linear plant: the general construction of which the paper's LCCBF
(20)-(25) is the instance of model (3).

A linear plant with a first-order actuator lag,

    dx/dt = A x + B e,    de/dt = (u - e) / xi,

has the lag-ahead prediction ``x^ = x + xi dx/dt = x + xi (A x + B e)``, which obeys

    dx^/dt = (A x + B e) + xi A (A x + B e) + xi B (u - e) / xi = A x^ + B u

exactly: the prediction is driven by the command as the lag-free plant is by its input. So a
CBF ``h`` of the lag-free plant ``dx/dt = A x + B u`` gives the CBF ``h(x^)`` of the lagged one,
with Lie derivatives ``L_f = grad h(x^) . A x^`` and ``L_g = grad h(x^) . B`` (the paper's
(22)-(23) for A, B of (3)). Here ``h`` is a quadratic ``x^T Q x + q^T x + d``, as the lane CBF
(13) is. `lane_plant` and `lane_barrier` write model (3) and (13) in this form; the tests check
that the construction then gives `lanekeep_env.model.barriers.lccbf`, and its filters today's.

The sampled filter needs the plant's exact zero-order hold: `zero_order_hold` discretises the
lagged plant ``z = (x, e)``, ``dz/dt = M z + N u``, over one period, so that the prediction
``x^_{k+1} = P (Phi z + Gamma u)`` is affine in the held ``u`` and ``h(x^_{k+1})`` quadratic in
it, with ``u^2`` coefficient ``(P Gamma)^T Q (P Gamma)``: concave (the condition an interval, the
command a clipped ``u_d``) exactly when that number is <= 0, which `sampled_condition` checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core.linalg import discretise
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import Params
from lanekeep_env.model.barriers import Barrier
from lanekeep_env.model.safety import Quadratic

Matrix = NDArray[np.float64]


def _square_and_vector(
    matrix_name: str, matrix: ArrayLike, vector_name: str, vector: ArrayLike
) -> tuple[Matrix, Matrix]:
    """Both as float arrays, or a ValueError unless the matrix is square, the vector of its
    size and both finite."""
    M, v = np.asarray(matrix, dtype=float), np.asarray(vector, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or v.shape != (M.shape[0],):
        raise ValueError(
            f"{matrix_name} {M.shape} must be square and {vector_name} {v.shape} a vector of "
            "its size"
        )
    if not (np.isfinite(M).all() and np.isfinite(v).all()):
        raise ValueError(f"{matrix_name} and {vector_name} must be finite")
    return M, v


@dataclass(frozen=True)
class LinearPlant:
    """``dx/dt = A x + B e`` with the lag ``de/dt = (u - e) / xi`` (``xi`` in s, > 0)."""

    A: Matrix
    B: Matrix
    xi: float

    def __post_init__(self) -> None:
        A, B = _square_and_vector("A", self.A, "B", self.B)
        if not (math.isfinite(self.xi) and self.xi > 0.0):
            raise ValueError(f"xi={self.xi!r}: must be > 0 (a lag to compensate)")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)

    def prediction(self, x: ArrayLike, e: ArrayLike) -> Matrix:
        """The lag-ahead prediction ``x^ = x + xi (A x + B e)`` (the paper's (20)), for one
        state ``x`` ``(n,)`` or a batch ``(N, n)`` with ``e`` ``(N,)``."""
        x = np.asarray(x, dtype=float)
        return x + self.xi * (x @ self.A.T + np.asarray(e, dtype=float)[..., None] * self.B)

    def lagged(self) -> tuple[Matrix, Matrix]:
        """``(M, N)`` of the lagged plant ``dz/dt = M z + N u`` in ``z = (x, e)``."""
        n = self.A.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n], M[n, n] = self.A, self.B, -1.0 / self.xi
        N = np.zeros(n + 1)
        N[n] = 1.0 / self.xi
        return M, N

    def projection(self) -> Matrix:
        """``P`` with ``x^ = P z``: ``[I + xi A, xi B]``."""
        return prediction_rows(self.lagged()[0], self.A.shape[0], self.xi)


def prediction_rows(M: Matrix, lag_index: int, xi: float) -> Matrix:
    """``P`` with ``P z = x + xi dx/dt`` for the lagged plant ``dz/dt = M z + N u``, ``x`` the
    states of ``z`` but the lag ``e`` (at ``lag_index``)."""
    rows = [i for i in range(M.shape[0]) if i != lag_index]
    return (np.eye(M.shape[0]) + xi * M)[rows]


@dataclass(frozen=True)
class QuadraticBarrier:
    """``h(x) = x^T Q x + q^T x + d`` (``Q`` symmetric)."""

    Q: Matrix
    q: Matrix
    d: float

    def __post_init__(self) -> None:
        Q, q = _square_and_vector("Q", self.Q, "q", self.q)
        if not np.array_equal(Q, Q.T):
            raise ValueError("Q must be symmetric: give (Q + Q^T)/2, which has the same form")
        if not math.isfinite(self.d):
            raise ValueError(f"d={self.d!r}: must be finite")
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "q", q)

    def value(self, x: ArrayLike) -> Matrix:
        """``h`` at one state ``(n,)`` (a 0-d array) or at each of a batch ``(N, n)``."""
        return quadratic_value(self.Q, self.q, self.d, x)

    def gradient(self, x: ArrayLike) -> Matrix:
        return quadratic_gradient(self.Q, self.q, x)


# The quadratic form's math, once, for a barrier in x (here) and one in the lagged state z
# (`lanekeep_env.model.linear_filter`), on one state (n,) or a batch (N, n).


def quadratic_value(Q: Matrix, q: Matrix, d: float, x: ArrayLike) -> Matrix:
    """``x^T Q x + q^T x + d``."""
    x = np.asarray(x, dtype=float)
    return np.einsum("...i,ij,...j->...", x, Q, x) + x @ q + d


def quadratic_gradient(Q: Matrix, q: Matrix, x: ArrayLike) -> Matrix:
    """``2 Q x + q`` (``Q`` symmetric)."""
    return 2.0 * np.asarray(x, dtype=float) @ Q + q


def lie_derivatives(Q: Matrix, q: Matrix, d: float, A: Matrix, B: Matrix, x: ArrayLike) -> Barrier:
    """The quadratic barrier at ``x`` and its Lie derivatives along ``dx/dt = A x + B u``."""
    grad = quadratic_gradient(Q, q, x)
    lf = np.einsum("...i,...i->...", grad, np.asarray(x, dtype=float) @ A.T)
    return Barrier(quadratic_value(Q, q, d, x), lf, grad @ B)


def quadratic_in_u(
    Q: Matrix, q: Matrix, d: float, free: ArrayLike, driven: Matrix, floor: Scalar
) -> Quadratic:
    """``h(free + driven u) - floor`` as ``a2 u^2 + a1 u + a0``: a barrier one hold ahead, whose
    prediction is affine in the held command, against the floor it must keep."""
    free = np.asarray(free, dtype=float)
    a1 = 2.0 * free @ Q @ driven + q @ driven
    return Quadratic(driven @ Q @ driven, a1, quadratic_value(Q, q, d, free) - floor)


def lag_compensating(
    plant: LinearPlant, h: QuadraticBarrier, x: ArrayLike, e: ArrayLike
) -> Barrier:
    """The LCCBF ``h(x^)`` and its Lie derivatives along ``dx^/dt = A x^ + B u``, for one state
    or a batch (as `LinearPlant.prediction` takes them)."""
    return lie_derivatives(h.Q, h.q, h.d, plant.A, plant.B, plant.prediction(x, e))


def zero_order_hold(plant: LinearPlant, dt: float) -> tuple[Matrix, Matrix]:
    """``(Phi, Gamma)``: ``z_{k+1} = Phi z_k + Gamma u`` under a command held for ``dt``
    (`lanekeep_env.core.linalg.discretise`, the exponential the dynamic car uses too)."""
    M, N = plant.lagged()
    Phi, Gamma = discretise(M, N[:, None], dt)
    return Phi, Gamma[:, 0]


def sampled_condition(
    plant: LinearPlant, h: QuadraticBarrier, z: ArrayLike, dt: float, gamma: float
) -> Quadratic:
    """``h(x^_{k+1}) - exp(-gamma dt) h(x^_k)`` as a quadratic in the held ``u``, at one state
    ``z = (x, e)``; a ValueError where it is not concave in ``u`` (the clipped-``u_d`` filter
    then does not apply)."""
    z = np.asarray(z, dtype=float)
    Phi, Gamma = zero_order_hold(plant, dt)
    P = plant.projection()
    floor = math.exp(-gamma * dt) * float(h.value(P @ z))
    a2, a1, a0 = quadratic_in_u(h.Q, h.q, h.d, P @ (Phi @ z), P @ Gamma, floor)
    if a2 > 0.0:
        raise ValueError(f"h one hold ahead is convex in u (u^2 coefficient {a2:.3g} > 0)")
    return Quadratic(float(a2), float(a1), float(a0))


def lane_plant(p: Params) -> LinearPlant:
    """Model (3) in ``x = (y_R, psi)``: ``dy/dt = V psi``, ``dpsi/dt = V e / l``."""
    return LinearPlant(np.array([[0.0, p.V], [0.0, 0.0]]), np.array([0.0, p.V / p.l]), p.xi)


def lane_barrier(p: Params) -> QuadraticBarrier:
    """The lane CBF (13), ``a psi^2 + b y psi + c y^2 + d`` (b as corrected in docs/erratum.md)."""
    a, b, c, d = p.lane_cbf_coefficients
    return QuadraticBarrier(np.array([[c, b / 2.0], [b / 2.0, a]]), np.zeros(2), d)
