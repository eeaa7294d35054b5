"""What the every-instant filter refuses: its count of instants beside what it does not serve,
and margins that leave it no state on a straight road or on a road of given bounds."""

from __future__ import annotations

from typing import Any

import numpy as np

from lanekeep_env.core import checks
from lanekeep_env.core.params import Params
from lanekeep_env.model.barriers import BarrierValue
from lanekeep_env.model.every_instant import MAX_INSTANTS, instants
from lanekeep_env.model.gusts import Gust
from lanekeep_env.model.hold_bounds import road_margins
from lanekeep_env.model.preview import RoadBounds


def check_design(who: str, count: object, sampled: bool) -> int:
    """`count` as an int in `[1, MAX_INSTANTS]`, for a design the filter serves: a
    ValueError for the instantaneous filter, which has no hold; on a curved road it takes a
    preview (`preview.check_preview`), on the tyre model what `check_tyre_options` allows."""
    count = checks.integer("instants", count, 1, MAX_INSTANTS)
    if not sampled:
        raise ValueError(
            f"{who}: instants={count} does not take sampled=False (it is the sampled filter's)"
        )
    return count


def check_tyre_options(who: str, preview: object, rate_invariant: object) -> None:
    """A ValueError for what the every-instant filter on the tyre model
    (`lanekeep_env.model.linear_every_instant`) does not take: a preview and the invariant
    set, which are built on model (3); a TypeError for a `rate_invariant` that is not a
    bool."""
    if not isinstance(rate_invariant, bool | np.bool_):
        raise TypeError(f"{who}: rate_invariant={rate_invariant!r}: must be a bool")
    values = {"preview": preview, "rate_invariant": rate_invariant}
    given = {
        "preview": preview is not None,
        "rate_invariant": rate_invariant is True or rate_invariant is np.True_,
    }
    named = [f"{name}={value!r}" for name, value in values.items() if given[name]]
    if named:
        built = "it is" if len(named) == 1 else "they are"
        raise ValueError(
            f"{who}: instants= on the tyre model takes disturbance_bound, steer_rate_max and "
            f"issf_epsilon, not {' or '.join(named)}: {built} built on model (3) only"
        )


def check_hold(
    who: str, value: BarrierValue, p: Params, dt: float, count: int, u_max: float, gust: Gust
) -> None:
    """A ValueError where a barrier at an instant is not concave in `u` (`admissible` needs
    it), or where the margins and the buffer leave the filter no state (its own barrier, and
    the lane's, are at most `d` of (13))."""
    held = instants(value, p, dt, count, u_max, gust)
    if not (np.all(held.own_curvature < 0.0) and np.all(held.lane_curvature < 0.0)):
        raise ValueError(f"{who}: a barrier at an instant of the hold is not concave in u")
    setting = f"instants={count} at dt={dt}"
    setting += f" with disturbance_bound={gust.bound}" if gust.bound else ""
    advice = _advice(held.buffer, p, count, ["a smaller bound"] if gust.bound else [])
    _refuse_no_state(who, setting, held.own_margin + held.buffer, held.lane_margin, p, advice)


def check_road_margins(who: str, design: Any, kappa_max: float, slope_max: float) -> None:
    """A ValueError where on a road of curvature up to `kappa_max` (1/m) changing at up to
    `slope_max` (1/m^2) the every-instant design's margins (`road_margins`) and buffer leave
    it no state, as `check_hold` says of a straight road."""
    p, hold, count = design.params, float(design.hold), int(design.instants)
    bounds = RoadBounds(kappa_max, slope_max, design.preview * p.V)
    value = design.method.value
    own, lane_margin = road_margins(value, p, hold, count, design.u_max, design.gust, bounds)
    buffer = instants(value, p, hold, count, design.u_max, design.gust).buffer
    setting = (
        f"instants={count} at dt={hold} with preview={design.preview} on a road of curvature "
        f"up to {kappa_max:g} 1/m, changing at up to {slope_max:g} 1/m^2,"
    )
    advice = _advice(buffer, p, count, ["a longer preview"] if np.any(slope_max) else [])
    _refuse_no_state(who, setting, own + buffer, lane_margin, p, advice)


def _advice(buffer: float, p: Params, count: int, beside: list[str]) -> str:
    """What can help a design that leaves no state: only a smaller bound where the buffer
    alone reaches `d` of (13); where the margins are what is left, more instants (below
    `MAX_INSTANTS`), a shorter hold, or what ``beside`` names."""
    if buffer >= p.lane_cbf_coefficients[3]:
        return (
            f"the buffer c_D = {buffer:.3g} alone reaches d, so no number of instants or hold "
            "can help: give a smaller bound"
        )
    return what_shrinks_the_margins(count, beside)


def what_shrinks_the_margins(count: int, beside: list[str]) -> str:
    """The advice where an every-instant design's margins are what leaves it no state, on
    model (3) or the tyre model: more instants (below `MAX_INSTANTS`), a shorter hold, or
    what ``beside`` names ("give more instants, a shorter dt or a smaller bound")."""
    changes = ["more instants"] if count < MAX_INSTANTS else []
    changes += ["a shorter dt", *beside]
    return "give " + " or ".join([", ".join(changes[:-1]), changes[-1]])


def _refuse_no_state(
    who: str, setting: str, floor: float, lane_margin: float, p: Params, advice: str
) -> None:
    """A ValueError where the own barrier's floor or the lane's margin reaches `d` of (13), the
    barriers' largest value: no state would meet them."""
    d = p.lane_cbf_coefficients[3]
    if floor >= d or lane_margin >= d:
        raise ValueError(
            f"{who}: {setting} leaves no state: the filter would keep its barrier above "
            f"{floor:.3g} and the lane's above {lane_margin:.3g}, and both are at most "
            f"d = {d:.3g}; {advice}"
        )
