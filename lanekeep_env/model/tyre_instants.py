"""The every-instant filter of `lanekeep_env.model.linear_every_instant` built for the tyre
model: its own barrier the tyre-model LCCBF's or BSCBF's, the lane's the tyre lane CBF, both in
the states ``(y_R, psi, e, v, r)``, the LCCBF's buffer under a disturbance bound
(`lccbf_buffer`), and the designs it refuses."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.params import Params
from lanekeep_env.model import gusts, tyre_lane, vehicle
from lanekeep_env.model.gusts import Gust
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.linear import QuadraticBarrier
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
    ValueError where it cannot serve even the lane's centre, the car straight and still
    (`check_serves_the_centre`)."""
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
    state."""
    if made.apply(np.zeros(len(made.own.g)), 0.0)[1].singular:
        said = f" and the buffer c_D = {made.buffer:.3g} (d = {made.own.c:.3g})"
        beyond = made.buffer >= made.own.c  # no number of instants can help
        raise ValueError(
            f"instants={made.count} at dt={dt} with disturbance_bound={bound}: the margins "
            f"between the instants{said if made.buffer else ''} leave the filter no command "
            "even at the lane's centre; give "
            + ("a smaller bound" if beyond else "more instants or a smaller bound")
        )
