"""The every-instant filter of `lanekeep_env.model.linear_every_instant` built for the tyre
model: its own barrier the tyre-model LCCBF's or BSCBF's, the lane's the tyre lane CBF, both in
the states ``(y_R, psi, e, v, r)``, and the designs it refuses."""

from __future__ import annotations

import numpy as np

from lanekeep_env.core.params import Params
from lanekeep_env.model import tyre_lane, vehicle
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
    channel, or the input-to-state-safe term ``robust`` on its own (a design has one or the
    other); a ValueError where it cannot serve even the lane's centre, the car straight and
    still (`check_serves_the_centre`)."""
    own = tyre_lane.tyre_model_filter(barrier, p, tyres, u_max, dt)
    lane = tyre_lane.lane_cbf_of(p, tyres, u_max).barrier
    Q = np.zeros((5, 5))
    Q[np.ix_(tyre_lane.CHASSIS, tyre_lane.CHASSIS)] = lane.Q
    channel = gust.channel if robust is None else robust.channel
    _, inputs = vehicle.continuous_model(p, tyres, channel)
    lane_in_z = QuadraticBarrier(Q, np.zeros(5), lane.d)
    args = (inputs[:, 1], gust.bound, rate, p, tyre_lane.LAG_INDEX, robust)
    made = LinearEveryInstant(own, lane_in_z, count, *args)
    check_serves_the_centre(made, dt, gust.bound)
    return made


def check_serves_the_centre(made: LinearEveryInstant, dt: float, bound: float) -> None:
    """A ValueError where the filter has no command at the lane's centre with the car straight
    and still (``z = 0``): its margins, which grow with the hold between the instants, the
    disturbance bound and the car's rates, then leave it next to no state."""
    if made.apply(np.zeros(len(made.own.g)), 0.0)[1].singular:
        raise ValueError(
            f"instants={made.count} at dt={dt} with disturbance_bound={bound}: the margins "
            "between the instants leave the filter no command even at the lane's centre; "
            "give more instants or a smaller bound"
        )
