"""Bounds on a barrier's second derivative along a hold, for the every-instant filter's margins.

A barrier here is a quadratic `B(x) = x'Qx + q'x + d` (`quadratic_form`), so along a hold
`B'' = 2 x_dot'Q x_dot + (2Qx + q)' x_ddot`, and `|B''| <= M` follows from bounds on `|x|`,
`|x_dot|` and `|x_ddot|` over the hold (`hold_box`, `curvature_bound`): on model (3), under a
disturbance of known bound, and on the small-angle model of a curved road, where the third
component is the steering beyond the previewed curvature (`lanekeep_env.model.preview`). A
function whose derivative is Lipschitz with constant `M` (here: continuous, and on each piece
between a road's breakpoints twice differentiable with `|B''| <= M`) lies at most
`M delta^2 / 8` below its chord over an interval of length `delta`: that is the margin
(`road_margins` on a road).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, preview
from lanekeep_env.model.barriers import BarrierValue, lane_cbf
from lanekeep_env.model.gusts import NO_GUST, Gust
from lanekeep_env.model.linear import QuadraticBarrier
from lanekeep_env.model.preview import RoadBounds

Array = NDArray[np.float64]


def quadratic_form(value: BarrierValue, p: Params) -> QuadraticBarrier:
    """The barrier as `B(x) = x'Qx + q'x + d` in the state `(y_R, psi, e)`: `Q`, `q` and `d`
    from its values at 0, at `+-` the unit vectors and at their pairwise sums, exact for a
    quadratic up to rounding (memoised on `p`)."""
    return p.derived(("quadratic_form", value), _quadratic_form, value, p)


def _quadratic_form(value: BarrierValue, p: Params) -> QuadraticBarrier:

    def at(*entries: tuple[int, float]) -> float:
        x = [0.0, 0.0, 0.0]
        for index, entry in entries:
            x[index] += entry
        return float(value((x[0], x[1], x[2]), p))

    d = at()
    Q, q = np.zeros((3, 3)), np.zeros(3)
    for i in range(3):
        plus, minus = at((i, 1.0)), at((i, -1.0))
        q[i], Q[i, i] = (plus - minus) / 2.0, (plus + minus) / 2.0 - d
    for i in range(3):
        for j in range(i + 1, 3):
            both = at((i, 1.0), (j, 1.0))
            Q[i, j] = Q[j, i] = (both - at((i, 1.0)) - at((j, 1.0)) + d) / 2.0
    return QuadraticBarrier(Q, q, d)


def hold_box(
    p: Params, dt: float, u_max: float, gust: Gust = NO_GUST, on_road: RoadBounds | None = None
) -> tuple[Array, Array, Array]:
    """Bounds on `|x|`, `|dx/dt|` and `|d^2x/dt^2|` over a hold of `dt` on model (3), from any
    state with `h >= 0` and `|e| <= u_max`, under any `|u| <= u_max` and any `gust` held
    over the hold; `on_road`: on the small-angle model of a curved road, with the third
    component the own barrier's `e - l kappa_P` (`preview`).

    `h >= 0` puts `(y_R, psi)` in the ellipse of (13), within `|y_R| <= Y`, `|psi| <= Psi`; `e`
    moves from its start towards `u`, so `|e| <= u_max`; `dpsi/dt = V e / l (+ d)` and
    `dy/dt = V psi (+ d)` then bound how far `psi` and `y_R` go in `dt`. On a road,
    `dpsi/dt` has `- V kappa`, `d^2 psi/dt^2` has `- V^2 kappa'` (almost everywhere), and
    `e - l kappa_P` moves at `de/dt - l V kappa_P'` (`preview.reference_rates`). Without lag
    (`xi = 0`, the model (2)) `e = u` and its rates are not defined: they are 0 here, and a
    barrier that reads `e` is refused by `curvature_bound`.
    """
    y_most, psi_most = lane.lane_extents(p)
    drift = gust.bound if gust.channel == "lateral_velocity" else 0.0
    yaw = gust.bound - drift
    kappa, slope = (0.0, 0.0) if on_road is None else on_road[:2]
    slope_p, curvature_p = (0.0, 0.0) if on_road is None else preview.reference_rates(on_road)
    E = u_max
    turn = p.V * E / p.l + yaw + p.V * kappa  # |dpsi/dt|
    Psi = float(psi_most) + turn * dt
    Y = float(y_most) + (p.V * Psi + drift) * dt
    rate = 2.0 * E / p.xi if p.xi > 0.0 else 0.0  # |u - e| / xi
    e_ddot = rate / p.xi if p.xi > 0.0 else 0.0
    x = _column(Y, Psi, E + p.l * kappa)
    x_dot = _column(p.V * Psi + drift, turn, rate + p.l * p.V * slope_p)
    x_ddot = _column(
        p.V * turn, p.V / p.l * rate + p.V * p.V * slope, e_ddot + p.l * p.V * p.V * curvature_p
    )
    return x, x_dot, x_ddot


def _column(*components: Any) -> Array:
    """`(3,)`, or `(3, N)` where the road's bounds are a row per car."""
    return np.stack(np.broadcast_arrays(*(np.asarray(c, dtype=np.float64) for c in components)))


def curvature_bound(
    value: BarrierValue,
    p: Params,
    dt: float,
    u_max: float,
    gust: Gust = NO_GUST,
    on_road: RoadBounds | None = None,
) -> Any:
    """`M >= |d^2 B/dt^2|` along every hold of `hold_box`, for the barrier `value`:
    `2 |x_dot|'|Q||x_dot| + (2 |Q||x| + |q|)' |x_ddot|`, from `B'' = 2 x_dot'Q x_dot +
    (2Qx + q)' x_ddot`. A float; an `(N,)` array where `on_road` holds a row per car."""
    form = quadratic_form(value, p)
    x, x_dot, x_ddot = hold_box(p, dt, u_max, gust, on_road)
    if p.xi == 0.0 and (np.any(form.Q[2] != 0.0) or form.q[2] != 0.0):
        raise ValueError("a barrier that reads e has no bounded rate on the lag-free model")
    Q = np.abs(form.Q)
    gradient = 2.0 * np.einsum("ij,j...->i...", Q, x) + np.abs(form.q).reshape(
        (3,) + (1,) * (x.ndim - 1)
    )
    bound = 2.0 * np.einsum("i...,ij,j...->...", x_dot, Q, x_dot) + np.sum(
        gradient * x_ddot, axis=0
    )
    return float(bound) if bound.ndim == 0 else bound


def road_margins(
    value: BarrierValue,
    p: Params,
    dt: float,
    count: int,
    u_max: float,
    gust: Gust,
    bounds: RoadBounds,
) -> tuple[Any, Any]:
    """The chord margins `M delta^2 / 8` of the own barrier and the lane's on a road of
    `bounds` (`preview.RoadBounds`): floats, or `(N,)` arrays of a row per car."""
    chord = (dt / count) ** 2 / 8.0
    own = curvature_bound(value, p, dt, u_max, gust, bounds) * chord
    return own, curvature_bound(lane_cbf, p, dt, u_max, gust, bounds) * chord
