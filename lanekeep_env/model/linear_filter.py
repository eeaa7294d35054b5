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
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from lanekeep_env.core import ops
from lanekeep_env.core.linalg import affine, discretise, dot
from lanekeep_env.core.ops import Scalar
from lanekeep_env.model.barriers import Barrier
from lanekeep_env.model.linear import (
    Matrix,
    QuadraticBarrier,
    prediction_rows,
)
from lanekeep_env.model.safety import FilterOutput, Quadratic, nearest_feasible, safety_filter


@dataclass(frozen=True, eq=False)
class QuadraticFilter:
    """The filter of ``B(z) = z^T H z + g^T z + c`` on ``dz/dt = M z + N u``, with gain
    ``gamma`` (1/s), steering limit ``u_max`` and the hold ``dt`` of the sampled filter (None:
    the continuous (10)-(11)). Its math is `FlatFilter`'s, componentwise: the same numbers for
    one state in floats, a batch in numpy and compiled code."""

    H: Matrix
    g: Matrix
    c: float
    M: Matrix
    N: Matrix
    gamma: float
    u_max: float
    dt: float | None
    flat: FlatFilter = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = len(self.g)
        Phi, Gamma = np.eye(n), np.zeros(n)
        if self.dt is not None:
            Phi, Gamma = discretise(self.M, self.N[:, None], self.dt)
            Gamma = Gamma[:, 0]
            a2 = float(Gamma @ self.H @ Gamma)
            if not a2 < 0.0:
                raise ValueError(
                    f"the barrier one hold of dt={self.dt} ahead is not concave in u (u^2 "
                    f"coefficient {a2:.3g}); use sampled=False"
                )
        decay = math.exp(-self.gamma * self.dt) if self.dt is not None else 0.0
        flat = FlatFilter(
            _flat(self.H),
            _flat(2.0 * self.H),
            _flat(self.g),
            float(self.c),
            _flat(Phi),
            _flat(2.0 * self.H @ Gamma),
            float(self.g @ Gamma),
            float(Gamma @ self.H @ Gamma),
            decay,
            _flat(self.M),
            _flat(self.N),
            (0.0,) * n,
            float(self.gamma),
            float(self.u_max),
        )
        object.__setattr__(self, "flat", flat)

    def value(self, z: ArrayLike) -> Scalar:
        return barrier_value(self.flat, _columns(z))

    def with_lie(self, z: ArrayLike) -> Barrier:
        return Barrier(*lie_derivatives_of(self.flat, _columns(z)))

    def condition(self, z: ArrayLike) -> Quadratic:
        """``B(z_{k+1}) - exp(-gamma dt) B(z)`` as a quadratic in the held ``u``."""
        z = _columns(z)
        return Quadratic(*sampled_condition(self.flat, z, barrier_value(self.flat, z)))

    def apply(self, z: ArrayLike, u_d: Scalar) -> tuple[Scalar, FilterOutput]:
        """``(B(z), filter output)``: the continuous filter (10)-(11), or the sampled one, which
        keeps the saturated ``u_d`` where it meets the condition and otherwise sends the nearest
        command that does (`nearest_feasible`)."""
        if self.dt is None:
            return continuous_step(self.flat, _columns(z), u_d)
        return sampled_step(self.flat, _columns(z), u_d, True)


class FlatFilter(NamedTuple):
    """A `QuadraticFilter` as its componentwise math reads it: each matrix flattened row by
    row, as tuples of floats (`lanekeep_env.core.linalg.affine`'s layout). ``H2 = 2 H``;
    ``Phi``, the hold's response to the state; ``w = 2 H Gamma``, ``v = g . Gamma`` and
    ``a2 = Gamma H Gamma``, the condition's coefficients in ``u`` (computed once);
    ``decay = exp(-gamma dt)`` (0 for the continuous filter, whose ``Phi`` is the identity);
    ``zero``, a zero column."""

    H: tuple[float, ...]
    H2: tuple[float, ...]
    g: tuple[float, ...]
    c: float
    Phi: tuple[float, ...]
    w: tuple[float, ...]
    v: float
    a2: float
    decay: float
    M: tuple[float, ...]
    N: tuple[float, ...]
    zero: tuple[float, ...]
    gamma: float
    u_max: float


def barrier_value(f: FlatFilter, z: tuple[Any, ...]) -> Any:
    """``B(z) = (H z + g) . z + c``, ``z`` as components (floats, or columns of a batch)."""
    return dot(affine(f.H, z, f.g, (1.0,)), z) + f.c


def lie_derivatives_of(f: FlatFilter, z: tuple[Any, ...]) -> tuple[Any, Any, Any]:
    """``(B, L_f B, L_g B)`` at ``z``: the gradient ``2 H z + g`` along ``M z`` and ``N``."""
    gradient = affine(f.H2, z, f.g, (1.0,))
    drift = affine(f.M, z, f.zero, (0.0,))
    return barrier_value(f, z), dot(gradient, drift), dot(gradient, f.N)


def sampled_condition(f: FlatFilter, z: tuple[Any, ...], now: Any) -> tuple[Any, Any, Any]:
    """``(a2, a1, a0)`` of ``B(Phi z + Gamma u) - decay B(z)``: ``a1 = w . Phi z + v``."""
    free = affine(f.Phi, z, f.zero, (0.0,))  # the hold's response to u = 0
    return f.a2, dot(f.w, free) + f.v, barrier_value(f, free) - f.decay * now


def sampled_step(
    f: FlatFilter, z: tuple[Any, ...], u_d: Any, shortcut: bool
) -> tuple[Any, FilterOutput]:
    """``(B(z), output)`` of the sampled filter: the saturated ``u_d`` where it meets the
    condition, the nearest command that does elsewhere. ``shortcut`` skips the clipping where
    every command is kept (worth a branch in Python and numpy, not in a vector loop)."""
    now = barrier_value(f, z)
    a2, a1, a0 = sampled_condition(f, z, now)
    u_saturated = ops.clip(u_d, -f.u_max, f.u_max)
    rejected = ops.short_of((a2 * u_saturated + a1) * u_saturated + a0, 0.0)
    if shortcut and not ops.any_true(rejected):  # as most commands are: no interval to clip into
        return now, FilterOutput(u_saturated, rejected, rejected)
    out = nearest_feasible(u_d, Quadratic(a2, a1, a0), f.u_max)
    u = ops.select(rejected, out.u, u_saturated)
    return now, FilterOutput(u, rejected & out.active, rejected & out.singular)


def continuous_step(f: FlatFilter, z: tuple[Any, ...], u_d: Any) -> tuple[Any, FilterOutput]:
    """``(B(z), output)`` of the continuous filter (10)-(11) on ``B``."""
    h, lf, lg = lie_derivatives_of(f, z)
    return h, safety_filter(u_d, Barrier(h, lf, lg), f.gamma, f.u_max)


def _flat(matrix: ArrayLike) -> tuple[float, ...]:
    return tuple(np.asarray(matrix, dtype=float).reshape(-1).tolist())


def _columns(z: ArrayLike) -> tuple[Any, ...]:
    """One state ``(n,)`` as floats, a batch ``(N, n)`` as its columns."""
    z = np.asarray(z, dtype=float)
    return tuple(z.tolist()) if z.ndim == 1 else tuple(z[:, i] for i in range(z.shape[1]))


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
