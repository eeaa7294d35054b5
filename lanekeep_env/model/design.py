"""A safety filter's specification, apart from any env: barrier, parameters, hold and limit.

[design_filter][lanekeep_env.model.design.design_filter] turns a barrier's name, the car and the
filter's own parameter overrides into a validated
[FilterDesign][lanekeep_env.model.filter_design.FilterDesign] (the value itself, with the
barriers' rules, is in `lanekeep_env.model.filter_design`; its names are re-exported here). The
single-env and vector wrappers, the compiled vector filter and the evaluation engine all take
this one value, so that a filter means the same thing wherever it runs. The barrier is named,
not held as a function object, so that a design survives `copy.deepcopy` and pickling
unchanged.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from typing import Any

from lanekeep_env import road
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DELTA_MAX_RANGE, DT_RANGE
from lanekeep_env.core.params import Params
from lanekeep_env.model import (
    barriers,
    every_instant_checks,
    gusts,
    issf,
    rate_limit,
    safety,
    tyre_lane,
)
from lanekeep_env.model.filter_design import BARRIER_NAMES as BARRIER_NAMES
from lanekeep_env.model.filter_design import FILTER_CHOICES as FILTER_CHOICES
from lanekeep_env.model.filter_design import FILTER_MODELS as FILTER_MODELS
from lanekeep_env.model.filter_design import RULES as RULES
from lanekeep_env.model.filter_design import BarrierRule as BarrierRule
from lanekeep_env.model.filter_design import FilterDesign as FilterDesign
from lanekeep_env.model.preview import check_preview
from lanekeep_env.model.rate_invariant import check_rate_invariant
from lanekeep_env.model.vehicle import Tyres, tyres_of


def sampled_period_limit(p: Params) -> float:
    """The sampled LCCBF filter's period rule: `min(xi, l/V) / 2` (`l/(2V)` without lag), in s.

    A rule drawn from measured periods, not a guarantee. What the sampled filter proves is
    `h_lc >= 0` at the sample instants while it is feasible, on its model; between samples h is
    measured, and so is this rule: `scripts/sampled_period.py` drove 2000 states of S_lc ∩ S~
    with worst-case and random commands for 10 s at lags of 0.05 to 1 s and speeds of 5 to
    30 m/s, checking h at and 16 times between the updates; the longest period that kept
    h >= -1e-9 was 1.4 to 6 times this one everywhere (docs/filters.md, "Which control periods
    were measured safe"). A sampled LCCBF filter built with a longer period issues a
    [LongPeriodWarning][lanekeep_env.model.design.LongPeriodWarning].

    Args:
        p: the car's parameters; reads `xi` (s), `l` (m) and `V` (m/s).

    Returns:
        The period, s: 0.135 s at Table I.
    """
    travel = p.l / p.V  # the time to drive one wheelbase
    return (min(p.xi, travel) if p.xi > 0 else travel) / 2.0


def design_filter(
    barrier: str,
    car: Params,
    dt: float,
    u_max: float,
    *,
    sampled: bool = True,
    owner: str | None = None,
    overrides: Mapping[str, float] | None = None,
    road_curvature: float = 0.0,
    feedforward: str = "full",
    margin: float = 0.0,
    tyres: Tyres | str | Mapping[str, float] | None = None,
    instants: int | None = None,
    disturbance_bound: float = 0.0,
    disturbance_channel: str = "lateral_velocity",
    steer_rate_max: float | None = None,
    issf_epsilon: float | None = None,
    issf_lambda: float = 0.0,
    preview: float | None = None,
    rate_invariant: bool = False,
) -> FilterDesign:
    """The design of the filter on `barrier` for a car with parameters `car`.

    `overrides` override the car's parameters in the filter's own model (its gains, or a model
    symbol in which the filter's model differs from the car, e.g. `xi=0.2`). `owner` names
    the caller in error messages (a wrapper class), defaulting to the barrier's name. On a road
    whose curvature reaches `road_curvature` (1/m), the filter keeps the car in the lane
    narrowed by [lane_narrowing][lanekeep_env.road.centerline.lane_narrowing], using the road as
    `feedforward` says. `margin` (m) narrows the filter's lane by as much again on each side,
    for what its model misses: with it, `h >= 0` keeps every corner at least `margin` inside
    the car's lane.

    Args:
        barrier: the barrier's name: `"cbf"`, `"lccbf"`, `"bscbf"` or `"hocbf"`.
        car: the car's parameters, the filter's model unless `overrides` say otherwise.
        dt: control period, s, in `[1e-4, 1]`; the sampled filter's hold.
        u_max: steering limit `tan(delta_max)`, dimensionless, up to `tan(80°)`.
        sampled: True (default) for the sampled-data filter over a hold of `dt`, False for
            the paper's instantaneous filter (10)-(11).
        owner: the caller's name in error messages; None: the barrier's name.
        overrides: the filter's own gains, those its barrier takes (`gamma` and `gamma_ho` in
            1/s, `k_y` in 1/m, `mu` and `k_psi` dimensionless), and model symbols in which its
            model differs from the car (units as in [Params][lanekeep_env.core.params.Params]).
        road_curvature: the sharpest curvature of the roads the filter drives, 1/m, in
            `[0, 0.2]`; 0 for a straight road.
        feedforward: what the filter knows of a curved road: `"full"` (default), `"curvature"`
            or `"none"`.
        margin: the lane the filter keeps free on each side, m, at least 0 and below the room
            the lane leaves the car.
        tyres: None (default) to design on model (3); tyres as the env takes them (`"dry"`,
            `"wet"`, a dict of fields or a [Tyres][lanekeep_env.model.vehicle.Tyres]) to design
            on the dynamic single-track model with those tyres
            ([tyre_model_filter][lanekeep_env.model.tyre_lane.tyre_model_filter]): LCCBF and
            BSCBF, on straight roads.
        instants: None (default), or how many instants of each hold the filter checks, 1 to
            1024, keeping its barrier and the lane's >= 0 at every instant
            ([every_instant][lanekeep_env.model.every_instant]): sampled filters on model (3);
            on a curved road with `preview`; with `tyres`, LCCBF and BSCBF on the tyre model
            ([linear_every_instant][lanekeep_env.model.linear_every_instant]), beside
            `disturbance_bound`, `steer_rate_max` and `issf_epsilon` only.
        disturbance_bound: the largest disturbance the every-instant filter is to withstand,
            m/s on the lateral velocity, rad/s on the yaw rate, held over each hold; 0 (default)
            for none. With `instants`, for LCCBF and the lag-free CBF
            ([buffer][lanekeep_env.model.gusts.buffer]); with `tyres`, for LCCBF (with its
            buffer, [lccbf_buffer][lanekeep_env.model.tyre_instants.lccbf_buffer]) and BSCBF.
        disturbance_channel: `"lateral_velocity"` (default) or `"yaw_rate"`.
        steer_rate_max: None (default), or the steering-rate limit of the car's motor, rad/s
            in `(0, 100]`: with `instants`, the filter sends only commands the lagged steering
            follows within it ([rate_limit][lanekeep_env.model.rate_limit]); not for the
            lag-free CBF.
        issf_epsilon: None (default), or `eps_0` of the tunable input-to-state-safe term for a
            disturbance of unknown bound on `disturbance_channel`, in `[1e-6, 1e6]` (s/m^2 on
            the lateral velocity, s on the yaw rate); with `instants`, not beside a
            `disturbance_bound` ([issf][lanekeep_env.model.issf]); with `tyres`, for LCCBF
            and BSCBF.
        issf_lambda: `lam >= 0` of `eps(B) = eps_0 exp(lam B)`; 0 (default): constant.
        preview: None (default), or how far ahead the every-instant filter previews the
            road's curvature, s in `(0, 10]`: needed by `instants` on a curved road, and only
            there ([preview][lanekeep_env.model.preview]).
        rate_invariant: with `steer_rate_max`, also keep the state in the set that the
            filter provably never leaves and is never singular in
            ([rate_invariant][lanekeep_env.model.rate_invariant]); False by default, not
            beside a disturbance bound, an ISSf term or a preview.

    Returns:
        The validated design; its `hold` is `dt` if `sampled`, else None.

    Raises:
        ValueError: an unknown barrier or feedforward, a value out of its range (`dt`,
            `u_max`, `road_curvature`, `margin`, or an override, as
            [Params][lanekeep_env.core.params.Params] checks it), a feedforward other than
            `"full"` on a straight road, `xi = 0` for BSCBF or HOCBF (which divide by the lag),
            a road too sharp for the car and lane, or a sampled barrier that is not concave
            in `u` one hold ahead; with `tyres`, a barrier, road or gain the tyre model does not
            take, or a car it cannot serve (see
            [check_tyre_design][lanekeep_env.model.tyre_lane.check_tyre_design]); `instants`
            out of its range, or beside `sampled=False`, or on a curved road without
            `preview`, or with `tyres` beside `preview` or `rate_invariant`;
            a `preview` out of its range, without `instants` or on a straight road; a
            `disturbance_bound` out of `[0, 10]`, without `instants`, on another barrier, or
            whose margins and buffer leave the filter no command at the lane's centre; a
            `steer_rate_max` out of its range, without `instants` or for the lag-free CBF;
            `rate_invariant` without `steer_rate_max`, beside a disturbance, ISSf or preview,
            or where it leaves no set.
        TypeError: `car` is not a Params, `overrides` is not a dict with string keys or names
            a parameter the barrier does not take, or a value of the wrong type.

    Warns:
        LongPeriodWarning: a sampled LCCBF filter at a `dt` beyond
            [sampled_period_limit][lanekeep_env.model.design.sampled_period_limit] of the car
            or of the filter's model (not with `instants`, which is proven at every period).
    """
    checks.choice("barrier", barrier, tuple(RULES))
    sampled = checks.flag("sampled", sampled)
    if not isinstance(car, Params):
        raise TypeError(f"car={car!r}: must be a Params")
    dt = checks.in_range("dt", dt, *DT_RANGE, "s", low_open=False)
    u_max = checks.in_range("u_max", u_max, 0.0, math.tan(DELTA_MAX_RANGE[1]) * 1.0001)
    rule, who = RULES[barrier], owner or barrier
    feedforward = checks.choice("feedforward", feedforward, safety.FEEDFORWARDS)
    if feedforward != "full" and not road_curvature:  # it would change nothing: say so
        raise ValueError(
            f"{who}: feedforward={feedforward!r} on a straight road, which has "
            "none to give (it only takes effect on a curved road)"
        )
    own = _own_params(
        rule, who, car, checks.mapping("overrides", overrides), road_curvature, margin
    )
    if rule.needs_lag and own.xi <= 0:
        raise ValueError(
            f"xi={own.xi}: {who} divides by the lag and needs xi > 0; "
            "use the cbf or lccbf filter for the lag-free model"
        )
    method = barriers.BARRIERS[barrier]
    channel, given_issf = disturbance_channel, issf_epsilon is not None
    gust = gusts.check_gust(
        who, barrier, disturbance_bound, channel, instants, given_issf, tyres=tyres is not None
    )
    if steer_rate_max is not None and instants is None:
        rate_limit.check_rate(who, barrier, steer_rate_max, instants, own)  # says it needs them
    if rate_invariant is not False and instants is None:  # says what it needs
        check_rate_invariant(who, rate_invariant, None, 0.0, None, None)
    robust = issf.check_issf(who, issf_epsilon, issf_lambda, channel, instants, gust.bound)
    ahead = check_preview(who, preview, instants, bool(road_curvature), feedforward)
    rate = None
    if instants is not None:
        instants = every_instant_checks.check_design(who, instants, sampled)
        rate = rate_limit.check_rate(who, barrier, steer_rate_max, instants, own)
    if instants is not None and tyres is None:
        every_instant_checks.check_hold(who, method.value, own, dt, instants, u_max, gust)
        made = FilterDesign(
            barrier,
            own,
            dt,
            u_max,
            feedforward,
            None,
            instants,
            gust,
            rate,
            robust,
            ahead,
            check_rate_invariant(who, rate_invariant, rate, gust.bound, robust, ahead),
        )
        if ahead is not None:  # what the design knows of the road: its sharpest curvature
            every_instant_checks.check_road_margins(who, made, float(road_curvature), 0.0)
        return made
    if sampled and barrier == "lccbf" and instants is None:
        _warn_beyond_the_measured_period(who, dt, car, own)
    if tyres is not None:
        tyre_lane.check_tyre_design(who, barrier, overrides or {}, road_curvature)
        if instants is not None:  # the every-instant filter of any linear car, on tyres
            every_instant_checks.check_tyre_options(who, ahead, rate_invariant)
        hold, options = dt if sampled else None, (instants, gust, rate, robust)
        try:
            return FilterDesign(barrier, own, hold, u_max, feedforward, tyres_of(tyres), *options)
        except ValueError as error:
            # The same error, named: `tyre_instants.UnservedError` keeps its fields.
            error.args = (f"{who} on the tyre model: {error}",)
            raise
    if sampled and not safety.hold(method.value, own, dt).curvature < 0:
        raise ValueError(
            f"{who}: the barrier one hold ahead is not concave in u at dt={dt}; use sampled=False"
        )
    return FilterDesign(barrier, own, dt if sampled else None, u_max, feedforward)


def _own_params(
    rule: BarrierRule,
    who: str,
    car: Params,
    overrides: dict[str, Any],
    road_curvature: float,
    margin: float,
) -> Params:
    """The filter's own model: the car's, with the barrier's fixed symbols, the overrides and
    the lane narrowed for a road whose curvature reaches `road_curvature` and by `margin`."""
    checks.known_names(
        who, overrides, {"the gains": rule.gains, "the model symbols": rule.model_fields}
    )
    own = dataclasses.replace(car, **dict(rule.fixed), **overrides)
    kappa = checks.in_range("road_curvature", road_curvature, 0.0, road.KAPPA_MAX, "1/m", False)
    narrowing = road.lane_narrowing(own, kappa)
    room = own.y_max - narrowing - own.w / 2.0  # what the lane leaves the box on each side
    margin = checks.in_range("margin", margin, 0.0, max(room, 0.0), "m", low_open=False)
    if margin >= room:
        raise ValueError(
            f"margin={margin}: must be below {room:.3g} m, the room the lane "
            "leaves the car on each side"
        )
    own = road.lane_within(own, kappa, margin)
    return car if own == car else own  # shared: and with it the memo of its period constants


def _warn_beyond_the_measured_period(who: str, dt: float, car: Params, own: Params) -> None:
    slowest = min(sampled_period_limit(car), sampled_period_limit(own))
    if dt > slowest:
        warnings.warn(
            f"{who}: dt={dt} s is longer than {slowest:.3g} s = min(xi, l/V)/2, the longest "
            "control period at which the sampled filter was measured to keep h >= 0; beyond "
            "it the car can leave the lane (see lanekeep_env.model.design.sampled_period_limit)",
            LongPeriodWarning,
            stacklevel=4,  # the line that built the filter: design_filter's caller's caller
        )


class LongPeriodWarning(UserWarning):
    """A sampled LCCBF filter runs at a control period beyond the rule `min(xi, l/V)/2`.

    The rule ([sampled_period_limit][lanekeep_env.model.design.sampled_period_limit]) is drawn
    from measured periods, not a guarantee: what the sampled filter proves is `h_lc >= 0` at the
    sample instants while it is feasible; between samples it is measured.
    `warnings.simplefilter("ignore", LongPeriodWarning)` silences it on purpose.
    """
