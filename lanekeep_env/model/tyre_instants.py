"""The every-instant filter of `lanekeep_env.model.linear_every_instant` built for the tyre
model: its own barrier the tyre-model LCCBF's or BSCBF's, the lane's the tyre lane CBF, both in
the states ``(y_R, psi, e, v, r)``, the LCCBF's buffer under a disturbance bound
(`lccbf_buffer`), and the designs it refuses."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.params import Params
from lanekeep_env.model import gusts, tyre_lane, vehicle
from lanekeep_env.model.every_instant import concave_interval
from lanekeep_env.model.every_instant_checks import what_shrinks_the_margins
from lanekeep_env.model.gusts import Gust
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.linear import QuadraticBarrier, quadratic_gradient, quadratic_value
from lanekeep_env.model.linear_every_instant import LinearEveryInstant


def tyre_every_instant(
    barrier: str,
    p: Params,
    tyres: vehicle.Tyres,
    u_max: float,
    dt: float,
    count: int,
    gust: Gust,
    rate: float | None,
    robust: Issf | None = None,
) -> LinearEveryInstant:
    """The every-instant filter of the tyre-model filter on ``barrier``
    (`tyre_lane.tyre_model_filter`), in states ``(y_R, psi, e, v, r)``, with the tyre lane CBF
    (`tyre_lane.lane_cbf_of`) as the lane's barrier and the disturbance of ``gust`` on its
    channel (the LCCBF's floor decaying to `lccbf_buffer` above its margins), or the
    input-to-state-safe term ``robust`` on its own (a design has one or the other); a
    ValueError (`UnservedError`) where it cannot serve even the lane's centre, the car straight and
    still (`check_serves_the_centre`)."""
    own = tyre_lane.tyre_model_filter(barrier, p, tyres, u_max, dt)
    lane = tyre_lane.lane_cbf_of(p, tyres, u_max)
    Q = np.zeros((5, 5))
    Q[np.ix_(tyre_lane.CHASSIS, tyre_lane.CHASSIS)] = lane.barrier.Q
    channel = gust.channel if robust is None else robust.channel
    _, inputs = vehicle.continuous_model(p, tyres, channel)
    buffer = lccbf_buffer(lane, p.xi, inputs[:, 1], gust.bound) if barrier == "lccbf" else 0.0
    lane_in_z = QuadraticBarrier(Q, np.zeros(5), lane.level)
    args = (inputs[:, 1], gust.bound, rate, p, tyre_lane.LAG_INDEX, robust, buffer)
    made = LinearEveryInstant(own, lane_in_z, count, *args)
    check_serves_the_centre(made, dt, gust.bound)
    return made


def lccbf_buffer(
    lane: tyre_lane.TyreLaneCBF, xi: float, column: NDArray[np.float64], bound: float
) -> float:
    """``c_D = xi D max |dh/dx . E|`` over the boundary ``h = 0`` of the lane CBF
    ``h = d - x^T X x``: what the tyre-model LCCBF keeps its barrier above under a disturbance
    of bound ``D`` on the column ``column`` (``E``, in the states ``(y_R, psi, e, v, r)``).

    As on model (3) (`lanekeep_env.model.gusts.buffer`): ``h`` is concave and the LCCBF's
    barrier is ``h`` at the prediction ``x + xi f_0``, ``f_0`` the undisturbed drift, so
    ``dh/dt = dh/dx . (f_0 + E d) >= (h_lc - h) / xi - |dh/dx . E| D``; at ``h = 0`` and
    ``h_lc >= c_D`` the lane's ``h`` cannot fall. Its peak over the ellipse is
    `gusts.ellipse_buffer`'s, ``2 xi D sqrt(d E^T X E)``."""
    if np.any(np.delete(column, tyre_lane.CHASSIS)):
        raise ValueError("the disturbance's column must not drive the lag state")
    E = column[list(tyre_lane.CHASSIS)]
    return gusts.ellipse_buffer(-lane.barrier.Q, lane.level, E, xi, bound)


def check_serves_the_centre(made: LinearEveryInstant, dt: float, bound: float) -> None:
    """A ValueError where the filter has no command at the lane's centre with the car straight
    and still (``z = 0``): its margins, which grow with the hold between the instants, the
    disturbance bound and the car's rates, and the LCCBF's buffer then leave it next to no
    state. The error says what can help (`_refusal_advice`)."""
    if made.apply(np.zeros(len(made.own.g)), 0.0)[1].singular:
        given = f" with disturbance_bound={bound}" if bound else ""
        raise UnservedError(
            f"instants={made.count} at dt={dt}{given}: the filter has no command even at the "
            "lane's centre (the car straight and still); " + _refusal_advice(made, bound),
            made.buffer,
            made.own.c,
        )


class UnservedError(ValueError):
    """`check_serves_the_centre`'s refusal, with the design's buffer ``c_D`` (``buffer``) and
    its barrier's largest value ``d`` (``level``), for what records it."""

    def __init__(self, message: str, buffer: float, level: float) -> None:
        super().__init__(message)
        self.buffer, self.level = buffer, level

    def __reduce__(self) -> tuple[type[UnservedError], tuple[str, float, float]]:
        return UnservedError, (str(self), self.buffer, self.level)


def _refusal_advice(made: LinearEveryInstant, bound: float) -> str:
    """Why a filter cannot serve the lane's centre, and what to change: only a smaller bound
    where the buffer ``c_D`` reaches ``d``, the barrier's largest value; a shorter hold or a
    smaller bound where no command meets the conditions at the hold's end even without the
    margins between the instants (every number of instants asks that much; at ``z = 0`` the
    undisturbed barrier moves by ``O(dt^2)`` while its floor falls by ``O(dt)``, which is why
    a shorter hold can help where ``c_D < d``); else more instants (up to `MAX_INSTANTS`),
    which shrink the margins, or a shorter hold. The ISSf term is 0 at ``z = 0``, so it is
    never the cause."""
    c_D, d = f"c_D = {made.buffer:.3g}", f"d = {made.own.c:.3g}"
    in_place = ", or issf_epsilon= in its place (measured, not proven)"
    if made.buffer >= made.own.c:
        return (
            f"the buffer {c_D} reaches {d}, the barrier's largest value, and leaves no state "
            f"at any number of instants or hold; give a smaller bound{in_place}"
        )
    if bound and not _served_at_the_end(made):
        return (
            "no command meets the conditions at the hold's end under the bound, even without "
            f"the margins between the instants, so no number of instants can help (the buffer "
            f"{c_D}, {d}); give a shorter dt or a smaller bound{in_place}"
        )
    give = what_shrinks_the_margins(made.count, ["a smaller bound"] if bound else [])
    with_buffer = f", with the buffer {c_D} ({d})," if made.buffer else ""
    return f"the margins between the instants{with_buffer} leave none; {give}"


def _served_at_the_end(made: LinearEveryInstant) -> bool:
    """Whether from ``z = 0`` some command within the steering limit and the rate box keeps
    both barriers above their floors at the hold's end without the margins, at both ends of
    the disturbance: a condition every number of instants asks, so where it fails none
    serves the lane's centre."""
    grid, own = made.grid, made.own
    reach = own.u_max if made.rate is None else min(own.u_max, made.params.xi * made.rate)
    low, high = -reach, reach
    for index, terms in enumerate(made.barriers):
        floor = 0.0
        if index == 0:  # the own barrier's floor without its margin, from B(0) = c
            floor = max(made.buffer + grid.decay[-1] * (terms.c - made.buffer), 0.0)
        for shift in (made.bound, -made.bound):
            at = shift * grid.Gamma_d[-1]
            value = float(quadratic_value(terms.H, terms.g, terms.c, at))
            slope = float(quadratic_gradient(terms.H, terms.g, at) @ grid.Gamma[-1])
            below, above, ok = concave_interval(terms.in_u[-1], slope, value - floor)
            if not ok:
                return False
            low, high = max(low, below), min(high, above)
    return low <= high
