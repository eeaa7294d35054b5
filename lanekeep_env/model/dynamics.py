"""Propagation of the lagged car over one control period under a zero-order hold.

``step`` takes a state ``(3,)`` with a float command, or a batch ``(N, 3)`` with commands ``(N,)``.

* ``model="linear"``: the small-angle model (3), propagated exactly. It is linear, so one period
  is ``x+ = Phi x + Gamma u`` with the closed-form matrices of `zoh`.
* ``model="kinematic"``: the single-track model (1) with the same lag. Its psi and e obey the same
  linear equations as (3), so they are propagated exactly too; only ``dy/dt = V sin(psi)`` differs,
  and it is integrated by Gauss-Legendre quadrature over the exact psi(t).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import ops
from lanekeep_env.core.ops import Scalar, State, stack, unstack
from lanekeep_env.core.params import Params

Array = NDArray[np.float64]
MODELS = ("linear", "kinematic")

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(5)


def _zoh_at(p: Params, t: float) -> tuple[Array, Array]:
    """Phi(t) and Gamma(t) of (3) held at a constant command for time t."""
    V, l, xi = p.V, p.l, p.xi
    if xi == 0.0:  # the lag-free model (2): e follows u at once
        decay, e_integral, u_integral = 0.0, 0.0, t
        e_double, u_double = 0.0, t * t / 2.0
    else:
        tau = t / xi
        rise = -math.expm1(-tau)  # 1 - exp(-t/xi)
        decay = 1.0 - rise
        e_integral = xi * rise  # int_0^t exp(-s/xi) ds
        u_integral = t - e_integral
        e_double = xi * u_integral  # int_0^t of e_integral(s) ds
        u_double = t * t / 2.0 - e_double
    phi = np.array(
        [
            [1.0, V * t, V * V / l * e_double],
            [0.0, 1.0, V / l * e_integral],
            [0.0, 0.0, decay],
        ]
    )
    gamma = np.array([V * V / l * u_double, V / l * u_integral, 1.0 - decay])
    return phi, gamma


def zoh(p: Params, dt: float) -> tuple[Array, Array]:
    """The exact discretisation of (3) over one period: ``x+ = Phi x + Gamma u``."""
    return _zoh_at(p, dt)


class ZohCoefficients(NamedTuple):
    """The non-trivial entries of ``Phi`` and ``Gamma`` as floats: ``y_psi = Phi[0, 1]`` etc."""

    y_psi: float
    y_e: float
    psi_e: float
    e_e: float
    y_u: float
    psi_u: float
    e_u: float


def zoh_coefficients(p: Params, dt: float) -> ZohCoefficients:
    """`zoh` as named floats, for componentwise propagation (memoised on ``p``)."""
    return p.derived(("zoh", dt), _zoh_coefficients, p, dt)


def _zoh_coefficients(p: Params, dt: float) -> ZohCoefficients:
    phi, gamma = zoh(p, dt)
    return ZohCoefficients(*phi[[0, 0, 1, 2], [1, 2, 2, 2]].tolist(), *gamma.tolist())


def _heading_at_nodes(p: Params, dt: float) -> tuple[Array, Array, Array]:
    """How psi(t) at the quadrature nodes depends on ``e`` and ``u``, and the nodes' weights."""
    return p.derived(("heading nodes", dt), _heading_nodes, p, dt)


def _heading_nodes(p: Params, dt: float) -> tuple[Array, Array, Array]:
    panels = 1 if p.xi == 0.0 else max(1, math.ceil(dt / (2.0 * p.xi)))
    width = dt / panels
    starts = width * np.arange(panels)
    times = (starts[:, None] + width * (_GAUSS_NODES + 1.0) / 2.0).ravel()
    weights = np.tile(_GAUSS_WEIGHTS * width / 2.0, panels)
    rows = [_zoh_at(p, float(t)) for t in times]
    psi_from_e = np.array([phi[1, 2] for phi, _ in rows])
    psi_from_u = np.array([gamma[1] for _, gamma in rows])
    return psi_from_e, psi_from_u, weights


def step(state: State, u: Scalar, p: Params, dt: float, model: str = "linear") -> Array:
    """One control period of the lagged car with ``u`` held constant (zero-order hold)."""
    return stack(*propagate(state, u, p, dt, model))


def advance_linear(
    m: ZohCoefficients, state: tuple[Scalar, Scalar, Scalar], u: Scalar
) -> tuple[Scalar, Scalar, Scalar]:
    """``Phi x + Gamma u`` for unstacked components, with the coefficients of `zoh`."""
    y, psi, e = state
    return (
        y + m.y_psi * psi + m.y_e * e + m.y_u * u,
        psi + m.psi_e * e + m.psi_u * u,
        m.e_e * e + m.e_u * u,
    )


def propagate(
    state: State, u: Scalar, p: Params, dt: float, model: str = "linear"
) -> tuple[Scalar, Scalar, Scalar]:
    """`step` on unstacked components: ``(y_R, psi, e)`` one period later."""
    y, psi, e = unstack(state)
    y_next, psi_next, e_next = advance_linear(zoh_coefficients(p, dt), (y, psi, e), u)
    if model == "linear":
        pass
    elif model == "kinematic":
        psi_from_e, psi_from_u, weights = _heading_at_nodes(p, dt)
        psi_nodes = (
            np.multiply.outer(psi, np.ones_like(weights))
            + np.multiply.outer(e, psi_from_e)
            + np.multiply.outer(u, psi_from_u)
        )
        swept = np.sin(psi_nodes) @ weights  # int_0^dt sin(psi(t)) dt
        y_next = y + p.V * (swept if ops.is_batch(swept) else float(swept))
    else:
        raise ValueError(f"model={model!r}: must be one of {MODELS}")
    return y_next, psi_next, e_next
