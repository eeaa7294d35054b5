"""The safety filter of a barrier quadratic in the lagged state of a linear plant.

A lagged linear car ``dz/dt = M z + N u`` (``z`` in the env's state order, the lag state ``e``
among them) and a barrier ``B(z) = z^T H z + g^T z + c`` give everything the filters need in
closed form:

* the Lie derivatives ``L_f B = grad B . M z`` and ``L_g B = grad B . N`` of the continuous
  filter (10)-(11), `lanekeep_env.model.safety.safety_filter`;
* one hold ahead, ``z_{k+1} = Phi z + Gamma u`` (exact, `lanekeep_env.core.linalg.discretise`),
  so the sampled condition ``B(z_{k+1}) - exp(-gamma dt) B(z)`` is the quadratic
  ``a2 u^2 + a1 u + a0`` with ``a2 = Gamma^T H Gamma``, the same at every state: concave when
  ``a2 < 0``, and then `lanekeep_env.model.safety.nearest_feasible` clips ``u_d`` into it.

The LCCBF of a lane barrier ``h(x)`` is ``B(z) = h(P z)`` with ``P z = x + xi dx/dt`` the
lag-ahead prediction (`lanekeep_env.model.linear`): ``H = P^T Q P``, ``g = P^T q``. The
backstepping CBF with the virtual controller ``e = -K x`` is
``h(S z) - (e + K S z)^2 / (2 mu)`` (``S`` picks ``x`` out of ``z``). Both are built here
(`lccbf_filter`, `bscbf_filter`); every function takes one state ``(n,)`` or a batch ``(N, n)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from lanekeep_env.core import ops
from lanekeep_env.core.linalg import discretise
from lanekeep_env.core.ops import Scalar
from lanekeep_env.model.barriers import Barrier
from lanekeep_env.model.linear import (
    Matrix,
    QuadraticBarrier,
    lie_derivatives,
    prediction_rows,
    quadratic_in_u,
    quadratic_value,
)
from lanekeep_env.model.safety import FilterOutput, Quadratic, nearest_feasible, safety_filter


@dataclass(frozen=True, eq=False)
class QuadraticFilter:
    """The filter of ``B(z) = z^T H z + g^T z + c`` on ``dz/dt = M z + N u``, with gain
    ``gamma`` (1/s), steering limit ``u_max`` and the hold ``dt`` of the sampled filter (None:
    the continuous (10)-(11))."""

    H: Matrix
    g: Matrix
    c: float
    M: Matrix
    N: Matrix
    gamma: float
    u_max: float
    dt: float | None
    _hold: tuple[Matrix, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.dt is None:
            return
        Phi, Gamma = discretise(self.M, self.N[:, None], self.dt)
        Gamma = Gamma[:, 0]
        a2 = float(Gamma @ self.H @ Gamma)
        if not a2 < 0.0:
            raise ValueError(
                f"the barrier one hold of dt={self.dt} ahead is not concave in u (u^2 "
                f"coefficient {a2:.3g}); use sampled=False"
            )
        object.__setattr__(self, "_hold", (Phi, Gamma, math.exp(-self.gamma * self.dt)))

    def value(self, z: ArrayLike) -> Scalar:
        return _scalar(quadratic_value(self.H, self.g, self.c, z))

    def with_lie(self, z: ArrayLike) -> Barrier:
        h, lf, lg = lie_derivatives(self.H, self.g, self.c, self.M, self.N, z)
        return Barrier(_scalar(h), _scalar(lf), _scalar(lg))

    def condition(self, z: ArrayLike) -> Quadratic:
        """``B(z_{k+1}) - exp(-gamma dt) B(z)`` as a quadratic in the held ``u``."""
        return self._condition(z, self.value(z))

    def _condition(self, z: ArrayLike, now: Scalar) -> Quadratic:
        Phi, Gamma, decay = self._hold
        free = np.asarray(z, dtype=float) @ Phi.T  # the hold's response to u = 0
        a2, a1, a0 = quadratic_in_u(self.H, self.g, self.c, free, Gamma, decay * now)
        return Quadratic(float(a2), _scalar(a1), _scalar(a0))

    def apply(self, z: ArrayLike, u_d: Scalar) -> tuple[Scalar, FilterOutput]:
        """``(B(z), filter output)``: the continuous filter (10)-(11), or the sampled one, which
        keeps the saturated ``u_d`` where it meets the condition and otherwise sends the nearest
        command that does (`nearest_feasible`)."""
        if self.dt is None:
            barrier = self.with_lie(z)
            return barrier.h, safety_filter(u_d, barrier, self.gamma, self.u_max)
        now = self.value(z)
        condition = self._condition(z, now)
        a2, a1, a0 = condition
        u_saturated = ops.clip(u_d, -self.u_max, self.u_max)
        rejected = ops.short_of((a2 * u_saturated + a1) * u_saturated + a0, 0.0)
        if not ops.any_true(rejected):  # as most commands are: no interval to clip into
            return now, FilterOutput(u_saturated, rejected, rejected)
        out = nearest_feasible(u_d, condition, self.u_max)
        u = ops.select(rejected, out.u, u_saturated)
        return now, FilterOutput(u, rejected & out.active, rejected & out.singular)


def _scalar(x: ArrayLike) -> Scalar:
    """A float for one state, the array for a batch."""
    x = np.asarray(x)
    return float(x) if x.ndim == 0 else x


def lccbf_filter(
    M: Matrix, N: Matrix, lag_index: int, xi: float, lane: QuadraticBarrier, **filter_args: Any
) -> QuadraticFilter:
    """The LCCBF ``h(x + xi dx/dt)`` of the lane barrier ``h`` (Theorem 2's construction)."""
    P = prediction_rows(M, lag_index, xi)
    return QuadraticFilter(P.T @ lane.Q @ P, P.T @ lane.q, lane.d, M, N, **filter_args)


def bscbf_filter(
    M: Matrix,
    N: Matrix,
    lag_index: int,
    lane: QuadraticBarrier,
    gain: Matrix,
    mu: float,
    **filter_args: Any,
) -> QuadraticFilter:
    """The backstepping CBF ``h(x) - (e + K x)^2 / (2 mu)`` with the virtual controller
    ``e = -K x`` (the paper's (26) has ``K = (k_y, k_psi)`` on model (3))."""
    S = prediction_rows(M, lag_index, 0.0)  # xi = 0: the rows of x
    gap = gain @ S
    gap[lag_index] += 1.0  # e + K x
    H = S.T @ lane.Q @ S - np.outer(gap, gap) / (2.0 * mu)
    return QuadraticFilter(H, S.T @ lane.q, lane.d, M, N, **filter_args)
