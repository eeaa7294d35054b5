"""A disturbance of known bound, as the every-instant filter takes it (`Gust`), and what it
costs the filter: the buffer `c_D` that LCCBF keeps `h_lc` above, and the lane narrowing whose
initial-state set is the robust filter's own.

A `Gust` adds `d` with `|d| <= D` to `dy_R/dt` (``"lateral_velocity"``) or to `dpsi/dt`
(``"yaw_rate"``) of model (3), held over each hold, as the env's gusts are. Held so, it moves
the state by `d` times a known response (`response`), and each barrier, concave in the state,
is concave in `d`: its least value over `[-D, D]` lies at one end. The derivation is in
docs/guarantees.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.limits import DISTURBANCE_MAX
from lanekeep_env.core.ops import Components
from lanekeep_env.core.params import Params
from lanekeep_env.model import lane
from lanekeep_env.model.vehicle import CHANNELS

Array = NDArray[np.float64]


class Gust(NamedTuple):
    """A disturbance the filter is given: at most `bound` in size (m/s on `"lateral_velocity"`,
    added to `dy_R/dt`; rad/s on `"yaw_rate"`, added to `dpsi/dt`), held over each hold."""

    channel: str = "lateral_velocity"
    bound: float = 0.0


NO_GUST = Gust()
"""No disturbance: the every-instant filter's default."""


def buffer(p: Params, gust: Gust) -> float:
    """`c_D = xi D max |dh/dx . E|` over the lane's ellipse `h >= 0`: what LCCBF keeps `h_lc`
    above so that a disturbance within `gust` cannot push `h` below 0 (docs/guarantees.md).

    Concavity of h gives `dh/dt >= (h_lc - h)/xi + (dh/dx . E) d`, so at `h_lc >= c_D` and
    `h = 0` the lane's h cannot fall. `dh/dx . E` is `2c y + b psi` on the lateral velocity
    (`E` is `y_R`'s unit column), `b y + 2a psi` on the yaw rate (`psi`'s); its peak on the
    ellipse is `ellipse_buffer`'s.
    """
    X, d = lane.lane_ellipse(p)
    column = np.eye(2)[0 if gust.channel == "lateral_velocity" else 1]
    return ellipse_buffer(X, d, column, p.xi, gust.bound)


def ellipse_buffer(X: Array, level: float, column: Array, xi: float, bound: float) -> float:
    """``xi D max |dh/dx . E|`` over the boundary ``x^T X x = d`` of the barrier
    ``h = d - x^T X x`` (``X`` positive definite, ``d`` its ``level``), for a disturbance of
    bound ``D`` along the column ``E``: the buffer of an LCCBF on ``h``, on model (3)
    (`buffer`) and on the tyre model (`lanekeep_env.model.tyre_instants.lccbf_buffer`) alike.

    ``dh/dx . E = -2 x^T X E`` peaks on the ellipse at ``2 sqrt(d E^T X E)``
    (Cauchy-Schwarz in ``X``'s inner product), at ``x`` along ``E``."""
    return float(2.0 * xi * bound * math.sqrt(level * float(column @ X @ column)))


def response(p: Params, times: Array, channel: str) -> Components:
    """`x(tau)` from 0 under a unit disturbance on `channel`: `y_R = tau` on the lateral
    velocity; `psi = tau`, `y_R = V tau^2 / 2` on the yaw rate; `e` untouched."""
    zero = np.zeros_like(times)
    if channel == "lateral_velocity":
        return times, zero, zero
    return p.V * times * times / 2.0, times, zero


def start_margin(p: Params, floor: float) -> float:
    """The lane narrowing `m` (m) whose S_lc ∩ S~ is `{h_lc >= floor, h >= floor}`.

    Narrowing the lane by `m` lowers only `d` of (13), to `d_m = (2 (y_max - m) - w)^2 / (4K)`,
    so both barriers drop by `d - d_m`; `d_m = d - floor` gives the set. A filter that keeps
    its barrier above `floor` and the lane's above less starts its own set there: evaluate it
    with ``Cell(start_margin=m)``. A ValueError where `floor >= d` (no state is left).
    """
    *_, c, d = p.lane_cbf_coefficients
    if not 0.0 <= floor < d:
        raise ValueError(
            f"a floor of {floor:.4g} above 0 leaves no state of S_lc ∩ S~: both barriers are "
            f"at most d = {d:.4g} of (13)"
        )
    K = -2.0 / c
    return p.y_max - (p.w + math.sqrt(4.0 * K * (d - floor))) / 2.0


def check_gust(
    who: str,
    barrier: str,
    bound: object,
    channel: object,
    count: object,
    used: bool = False,
    tyres: bool = False,
) -> Gust:
    """The `Gust` a filter is given: `bound` (>= 0, up to `DISTURBANCE_MAX`) on `channel`
    (`CHANNELS`); a ValueError where it is given without `instants` or, on model (3), to a
    filter other than LCCBF and the lag-free CBF (the buffer is LCCBF's; the lag-free CBF's
    design has `xi = 0`, and so none). On the tyre model (``tyres``) every filter takes it: its
    every-instant filter keeps the lane's barrier itself (`linear_every_instant`). `used`:
    whether something else reads the channel (the input-to-state-safe term), so that a channel
    without a bound is no mistake."""
    channel = checks.choice("disturbance_channel", channel, CHANNELS)
    bound = checks.in_range("disturbance_bound", bound, 0.0, DISTURBANCE_MAX, "", low_open=False)
    if not bound:
        if channel != CHANNELS[0] and not used:
            raise ValueError(
                f"{who}: disturbance_channel={channel!r} needs a disturbance_bound > 0 (or "
                "issf_epsilon=, which reads the channel too)"
            )
        return NO_GUST
    if count is None:
        raise ValueError(f"{who}: disturbance_bound={bound} needs instants= (e.g. 16)")
    if barrier not in ("lccbf", "cbf") and not tyres:
        raise ValueError(f"{who}: disturbance_bound is built for lccbf and cbf, not {barrier!r}")
    return Gust(channel, bound)
