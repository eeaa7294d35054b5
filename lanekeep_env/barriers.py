"""Barrier functions, their Lie derivatives and the closed-form safety filter, as pure functions.

Every function takes a state ``[y_R, psi, e]`` of shape ``(3,)`` or a batch ``(N, 3)`` and returns
floats or arrays of shape ``(N,)`` accordingly (see :mod:`lanekeep_env.ops`). The Lie
derivatives are along the lagged model (3) written control-affine as (18), except for :func:`cbf`,
the lag-free baseline, whose Lie derivatives are along the lag-free model (12) and ignore ``e``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from numpy.typing import ArrayLike

from lanekeep_env.ops import Scalar, unstack
from lanekeep_env.params import Params


class Barrier(NamedTuple):
    """A barrier ``h`` and its Lie derivatives, so that ``dh/dt = lf + lg * u``."""

    h: Scalar
    lf: Scalar
    lg: Scalar


def _lane_terms(y: Scalar, psi: Scalar, p: Params) -> Barrier:
    """h of (13) with b from ERRATA.md, and its Lie derivatives (15) along (12)."""
    a, b, c, d = p.lane_cbf_coefficients
    h = a * psi**2 + b * psi * y + c * y**2 + d
    lf = p.V * psi * (b * psi + 2.0 * c * y)
    lg = p.V * (2.0 * a * psi + b * y) / p.l
    return Barrier(h, lf, lg)


def lane_cbf(state: ArrayLike, p: Params) -> Scalar:
    """The lane CBF h (13)-(14), also the lifted h~ of Section IV: ``h >= 0`` keeps the box in."""
    y, psi, _ = unstack(state)
    return _lane_terms(y, psi, p).h


def predicted_state(state: ArrayLike, p: Params) -> tuple[Scalar, Scalar]:
    """The lag-compensating transformation (20): ``x_hat = x + xi * dx/dt``."""
    y, psi, e = unstack(state)
    return y + p.xi * p.V * psi, psi + p.xi * p.V * e / p.l


def cbf(state: ArrayLike, p: Params) -> Barrier:
    """The lag-free CBF (13), (15): the filter (16)-(17) that treats ``u`` as the steering."""
    y, psi, _ = unstack(state)
    return _lane_terms(y, psi, p)


def lccbf(state: ArrayLike, p: Params) -> Barrier:
    """The LCCBF (22) and its Lie derivatives (23): the lane CBF at the predicted state (20)."""
    return _lane_terms(*predicted_state(state, p), p)


def bscbf(state: ArrayLike, p: Params) -> Barrier:
    """The backstepping CBF (26) and its Lie derivatives (27). Needs ``xi > 0``."""
    y, psi, e = unstack(state)
    lane = _lane_terms(y, psi, p)
    gap = e + p.k_y * y + p.k_psi * psi  # e - u_v(x), with u_v = -k_y y_R - k_psi psi
    eta = gap / p.mu
    h = lane.h - gap**2 / (2.0 * p.mu)
    lf = lane.lf + lane.lg * e - eta * p.V * (p.k_y * psi + p.k_psi * e / p.l - e / (p.V * p.xi))
    lg = -eta / p.xi
    return Barrier(h, lf, lg)


def hocbf(state: ArrayLike, p: Params) -> Barrier:
    """The high-order CBF (28) and its Lie derivatives (29). Needs ``xi > 0``."""
    y, psi, e = unstack(state)
    a, b, c, _ = p.lane_cbf_coefficients
    lane = _lane_terms(y, psi, p)
    lane_rate = lane.lf + lane.lg * e  # L_F h~ of (19)
    h = lane_rate + p.gamma_ho * lane.h
    V2 = p.V**2
    curvature = (
        2.0 * c * V2 * psi**2
        + 3.0 * b * V2 * psi * e / p.l
        + 2.0 * c * V2 * y * e / p.l
        + 2.0 * a * V2 * e**2 / p.l**2
    )
    lf = p.gamma_ho * lane_rate - lane.lg * e / p.xi + curvature
    lg = lane.lg / p.xi
    return Barrier(h, lf, lg)


BARRIERS: dict[str, Callable[[ArrayLike, Params], Barrier]] = {
    "cbf": cbf,
    "lccbf": lccbf,
    "bscbf": bscbf,
    "hocbf": hocbf,
}
"""The four filters' barriers by name."""
