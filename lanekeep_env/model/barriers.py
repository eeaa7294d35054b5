"""Barrier functions, their Lie derivatives and the closed-form safety filter, as pure functions.

Every function takes a state `[y_R, psi, e]` of shape `(3,)` or a batch `(N, 3)` and returns
floats or arrays of shape `(N,)` accordingly (see `lanekeep_env.core.ops`). The Lie
derivatives are along the lagged model (3) written control-affine as (18), except for `cbf`,
the lag-free baseline, whose Lie derivatives are along the lag-free model (12) and ignore `e`.

What is proven, in continuous time on model (3), each filter with its own lag: LCCBF (Theorem 2,
while the filter is feasible) and BSCBF; the lag-free CBF only for the lag-free car (`xi = 0`).
HOCBF is not a valid CBF under the steering limit (the paper shows that it goes singular,
(30)-(31)). Everything else is measured.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from lanekeep_env.core.ops import Scalar, State, unstack
from lanekeep_env.core.params import Params


class Barrier(NamedTuple):
    """A barrier `h` and its Lie derivatives, so that `dh/dt = lf + lg * u`."""

    h: Scalar
    lf: Scalar
    lg: Scalar


def _lane_value(y: Scalar, psi: Scalar, p: Params) -> Scalar:
    """h of (13), with b from docs/erratum.md."""
    a, b, c, d = p.lane_cbf_coefficients
    return (a * psi + b * y) * psi + c * y * y + d


def _lane_terms(y: Scalar, psi: Scalar, p: Params) -> Barrier:
    """h of (13) and its Lie derivatives (15) along the lag-free model (12)."""
    a, b, c, _ = p.lane_cbf_coefficients
    lf = p.V * psi * (b * psi + 2.0 * c * y)
    lg = p.V * (2.0 * a * psi + b * y) / p.l
    return Barrier(_lane_value(y, psi, p), lf, lg)


def lane_cbf(state: State, p: Params) -> Scalar:
    """The lane CBF h (13)-(14), also the lifted h~ of Section IV: `h >= 0` keeps the box in."""
    y, psi, _ = unstack(state)
    return _lane_value(y, psi, p)


def predicted_state(state: State, p: Params) -> tuple[Scalar, Scalar]:
    """The lag-compensating transformation (20): `x_hat = x + xi * dx/dt`."""
    y, psi, e = unstack(state)
    # The constant factors first, so that a loop over cars multiplies instead of dividing.
    return y + p.xi * p.V * psi, psi + p.xi * p.V / p.l * e


def cbf(state: State, p: Params) -> Barrier:
    """The lag-free CBF (13), (15): the filter (16)-(17) that treats `u` as the steering."""
    y, psi, _ = unstack(state)
    return _lane_terms(y, psi, p)


def lccbf_value(state: State, p: Params) -> Scalar:
    """The LCCBF h_lc (22): the lane CBF at the predicted state (20)."""
    return _lane_value(*predicted_state(state, p), p)


def lccbf(state: State, p: Params) -> Barrier:
    """The LCCBF (22) and its Lie derivatives (23): the lane CBF's, at the predicted state (20)."""
    return _lane_terms(*predicted_state(state, p), p)


def _backstepping_gap(y: Scalar, psi: Scalar, e: Scalar, p: Params) -> Scalar:
    """`e - u_v(x)` of (26), with the virtual controller `u_v = -k_y y_R - k_psi psi`."""
    return e + p.k_y * y + p.k_psi * psi


def bscbf_value(state: State, p: Params) -> Scalar:
    """The backstepping CBF h_bs (26)."""
    y, psi, e = unstack(state)
    gap = _backstepping_gap(y, psi, e, p)
    # Squares as products: Python's float ** 2 is C's pow(), which can differ from x * x (what
    # numpy and numba compute) in the last bit; written so, floats, numpy and compiled agree.
    return _lane_value(y, psi, p) - gap * gap / (2.0 * p.mu)


def bscbf(state: State, p: Params) -> Barrier:
    """The backstepping CBF (26) and its Lie derivatives (27). Needs `xi > 0`."""
    y, psi, e = unstack(state)
    lane = _lane_terms(y, psi, p)
    eta = _backstepping_gap(y, psi, e, p) / p.mu
    lf = lane.lf + lane.lg * e - eta * p.V * (p.k_y * psi + p.k_psi * e / p.l - e / (p.V * p.xi))
    lg = -eta / p.xi
    return Barrier(bscbf_value((y, psi, e), p), lf, lg)


def hocbf_value(state: State, p: Params) -> Scalar:
    """The high-order CBF h_ho (28): `L_F h~ + gamma_ho h~`, with L_F h~ of (19)."""
    y, psi, e = unstack(state)
    lane = _lane_terms(y, psi, p)
    return lane.lf + lane.lg * e + p.gamma_ho * lane.h


def hocbf(state: State, p: Params) -> Barrier:
    """The high-order CBF (28) and its Lie derivatives (29). Needs `xi > 0`."""
    y, psi, e = unstack(state)
    a, b, c, _ = p.lane_cbf_coefficients
    lane = _lane_terms(y, psi, p)
    V2 = p.V * p.V  # products, not ** 2: see bscbf_value
    curvature = (
        2.0 * c * V2 * (psi * psi)
        + 3.0 * b * V2 * psi * e / p.l
        + 2.0 * c * V2 * y * e / p.l
        + 2.0 * a * V2 * (e * e) / (p.l * p.l)
    )
    lf = p.gamma_ho * (lane.lf + lane.lg * e) - lane.lg * e / p.xi + curvature
    lg = lane.lg / p.xi
    return Barrier(hocbf_value((y, psi, e), p), lf, lg)


BarrierValue = Callable[[State, Params], Scalar]
BarrierWithLie = Callable[[State, Params], Barrier]


class Method(NamedTuple):
    """A filter's barrier: its value alone, and its value with Lie derivatives."""

    value: BarrierValue
    with_lie: BarrierWithLie


BARRIERS: dict[str, Method] = {
    "cbf": Method(lane_cbf, cbf),
    "lccbf": Method(lccbf_value, lccbf),
    "bscbf": Method(bscbf_value, bscbf),
    "hocbf": Method(hocbf_value, hocbf),
}
"""The four filters' barriers by name."""
