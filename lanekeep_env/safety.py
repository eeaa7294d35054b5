"""The min-norm safety filter (9), in continuous time (10)-(11) and under a zero-order hold.

Both take floats for one state or ``(N,)`` arrays for a batch, like the rest of the package.

* :func:`safety_filter` is the paper's closed form (10)-(11). It enforces the CBF condition (8)
  at the sampling instant only, so under a zero-order hold the guarantee is approximate: with the
  command held for ``dt`` the barrier can dip below zero between updates.
* :func:`sampled_safety_filter` enforces the condition over the whole hold instead:
  ``B(x_{k+1}) >= exp(-gamma dt) B(x_k)``, with ``x_{k+1}`` the exact one-period prediction of the
  filter's linear model, the discrete-time counterpart of ``dB/dt >= -gamma B``. Every barrier
  here is a quadratic form in the state and the prediction is affine in ``u``, so the condition is
  a quadratic inequality in ``u`` with a closed-form min-norm solution. As ``dt -> 0`` it tends
  to (10)-(11).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from numpy.typing import ArrayLike

from lanekeep_env import dynamics, ops
from lanekeep_env.barriers import Barrier
from lanekeep_env.ops import Scalar, unstack
from lanekeep_env.params import Params


class FilterOutput(NamedTuple):
    """What a filter did: the command sent, whether it intervened, whether it was infeasible."""

    u: Scalar
    active: Scalar
    singular: Scalar


def safety_filter(u_d: Scalar, barrier: Barrier, gamma: float, u_max: float) -> FilterOutput:
    """The min-norm filter (9) in its closed form (10)-(11), then saturated at ``|u| <= u_max``.

    (10) keeps ``u_d`` where it meets ``lf + lg u >= -gamma h`` and otherwise takes the safe
    command (11), ``u_s = -(lf + gamma h) / lg``; at ``lg = 0`` it keeps ``u_d``. ``singular``
    marks states where no admissible command meets the condition: ``u_s`` lies beyond the
    steering limit, or ``lg = 0`` with ``lf + gamma h < 0`` (the HOCBF singularity (30)-(31)).
    The saturated command is then the best the car can do.
    """
    slack = barrier.lf + gamma * barrier.h  # dh/dt + gamma h at u = 0
    lg = barrier.lg
    needs_correction = (slack + lg * u_d < 0) & (lg != 0)
    u_s = -slack / ops.select(lg == 0, 1.0, lg)  # (11), guarded where (10) does not use it
    u = ops.select(needs_correction, u_s, u_d)
    u_sent = ops.clip(u, -u_max, u_max)
    active = u_sent != ops.clip(u_d, -u_max, u_max)
    singular = slack + abs(lg) * u_max < 0
    return FilterOutput(u_sent, active, singular)


class Quadratic(NamedTuple):
    """``q(u) = a2 u^2 + a1 u + a0``."""

    a2: Scalar
    a1: Scalar
    a0: Scalar


BarrierFn = Callable[[ArrayLike, Params], Barrier]


def barrier_after_hold(barrier: BarrierFn, state: ArrayLike, p: Params, dt: float) -> Quadratic:
    """The barrier one period ahead as a quadratic in the held command ``u``.

    The prediction uses the linear model (3) with the filter's parameters ``p``, exactly
    discretised. A quadratic is fixed by three values, taken at ``u = -1, 0, 1``.
    """
    y, psi, e = dynamics.propagate(unstack(state), 0.0, p, dt)
    m = dynamics.zoh_coefficients(p, dt)
    gy, gpsi, ge = m.y_u, m.psi_u, m.e_u
    at_zero = barrier((y, psi, e), p).h
    at_plus = barrier((y + gy, psi + gpsi, e + ge), p).h
    at_minus = barrier((y - gy, psi - gpsi, e - ge), p).h
    return Quadratic((at_plus + at_minus) / 2.0 - at_zero, (at_plus - at_minus) / 2.0, at_zero)


def sampled_safety_filter(
    u_d: Scalar, h_now: Scalar, h_next: Quadratic, gamma: float, dt: float, u_max: float
) -> FilterOutput:
    """The min-norm command in ``|u| <= u_max`` with ``h_next(u) >= exp(-gamma dt) h_now``.

    ``h_next`` must be concave (``a2 < 0``), as it is for every filter here; then the feasible
    commands form an interval and the filter clips ``u_d`` into it. ``singular`` marks states where
    no admissible command is feasible; the filter then sends the admissible command that
    maximises ``h_next``.
    """
    a2, a1 = h_next.a2, h_next.a1
    a0 = h_next.a0 - math.exp(-gamma * dt) * h_now
    best = ops.clip(-a1 / (2.0 * a2), -u_max, u_max)
    singular = (a2 * best + a1) * best + a0 < 0
    root = ops.sqrt(ops.clip(a1 * a1 - 4.0 * a2 * a0, 0.0, math.inf))
    low, high = (-a1 + root) / (2.0 * a2), (-a1 - root) / (2.0 * a2)
    u_feasible = ops.clip(ops.clip(u_d, low, high), -u_max, u_max)
    u = ops.select(singular, best, u_feasible)
    active = u != ops.clip(u_d, -u_max, u_max)
    return FilterOutput(u, active, singular)


def filter_command(
    barrier: BarrierFn, state: ArrayLike, u_d: Scalar, p: Params, u_max: float, dt: float | None
) -> tuple[Scalar, FilterOutput]:
    """``(barrier at the state, filter output)``: continuous (10)-(11) if ``dt`` is None, else
    sampled over a hold of ``dt``. ``p`` is the filter's model and gains."""
    state = unstack(state)
    if dt is None:
        values = barrier(state, p)
        return values.h, safety_filter(u_d, values, p.gamma, u_max)
    h_now = barrier(state, p).h
    h_next = barrier_after_hold(barrier, state, p, dt)
    return h_now, sampled_safety_filter(u_d, h_now, h_next, p.gamma, dt, u_max)
