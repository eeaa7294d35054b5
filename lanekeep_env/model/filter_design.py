"""A safety filter's specification as a value: the barrier's rules, and
[FilterDesign][lanekeep_env.model.filter_design.FilterDesign], which every filter takes.

[design_filter][lanekeep_env.model.design.design_filter] builds and validates one; this module
holds the value itself and what it checks of its options when it is built (as it is when read
from JSON).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lanekeep_env import road
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import MODEL_FIELDS, Params
from lanekeep_env.model import (
    barriers,
    every_instant,
    every_instant_checks,
    gusts,
    issf,
    rate_limit,
    safety,
    tyre_lane,
)
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.linear_every_instant import LinearEveryInstant
from lanekeep_env.model.linear_filter import QuadraticFilter
from lanekeep_env.model.preview import RoadAhead, ahead_on, check_preview
from lanekeep_env.model.rate_invariant import InvariantSet, check_rate_invariant
from lanekeep_env.model.rate_invariant import invariant_set as build_invariant_set
from lanekeep_env.model.tyre_instants import tyre_every_instant
from lanekeep_env.model.vehicle import Tyres


@dataclass(frozen=True)
class BarrierRule:
    """What a barrier needs of the filter's parameters.

    `gains`: the gains it reads; `fixed`: model symbols its own model pins, whatever the
    car's; `needs_lag`: whether its Lie derivatives divide by `xi`.
    """

    gains: tuple[str, ...] = ("gamma",)
    fixed: tuple[tuple[str, float], ...] = ()
    needs_lag: bool = False

    @property
    def model_fields(self) -> tuple[str, ...]:
        return tuple(f for f in MODEL_FIELDS if f not in dict(self.fixed))


RULES: dict[str, BarrierRule] = {
    "cbf": BarrierRule(fixed=(("xi", 0.0),)),  # the lag-free model (2)
    "lccbf": BarrierRule(),
    "bscbf": BarrierRule(gains=("gamma", "mu", "k_y", "k_psi"), needs_lag=True),
    "hocbf": BarrierRule(gains=("gamma", "gamma_ho"), needs_lag=True),
}
"""The rules of the four barriers of `lanekeep_env.model.barriers.BARRIERS`, by name:
the one registry of the filters' names, which every list of filters derives from."""
BARRIER_NAMES = tuple(RULES)
"""`("cbf", "lccbf", "bscbf", "hocbf")`: the filters, by the name of their barrier."""
FILTER_MODELS = ("linear", "dynamic")
"""What a filter's ``model=`` takes: the paper's model (3), or the dynamic single-track model
with linear tyres (`lanekeep_env.model.tyre_lane`)."""
FILTER_CHOICES = ("none", *BARRIER_NAMES)
"""What a `--filter` or `filter=` takes: no filter, or one of `BARRIER_NAMES`."""


@dataclass(frozen=True)
class FilterDesign:
    """A filter: the barrier's name, the filter's own [Params][lanekeep_env.core.params.Params],
    the control period of the sampled filter (`hold=None` for the paper's instantaneous
    (10)-(11)) and the steering limit `u_max = tan(delta_max)`. On a curved road, `feedforward`
    says what the filter knows of it (`lanekeep_env.model.safety.FEEDFORWARDS`), and
    `params.y_max` is the lane narrowed by
    [lane_narrowing][lanekeep_env.road.centerline.lane_narrowing] for the road's sharpest
    curvature.

    Built by [design_filter][lanekeep_env.model.design.design_filter], which validates it.

    Attributes:
        barrier: the barrier's name, one of `BARRIER_NAMES` (`"cbf"`, `"lccbf"`, `"bscbf"`,
            `"hocbf"`).
        params: the filter's own model and gains, with units as in
            [Params][lanekeep_env.core.params.Params]; `y_max` (m) already narrowed for the
            road and the margin.
        hold: the control period the sampled filter predicts over, s; None for the paper's
            instantaneous filter (10)-(11).
        u_max: the steering limit `tan(delta_max)`, dimensionless.
        feedforward: what the filter knows of a curved road: `"full"` (default),
            `"curvature"` or `"none"`.
        tyres: None (default) for a filter designed on model (3); the car's
            [Tyres][lanekeep_env.model.vehicle.Tyres] for one designed on the dynamic
            single-track model
            ([tyre_model_filter][lanekeep_env.model.tyre_lane.tyre_model_filter]), which reads
            states `(y_R, psi, e, v, r)`.
        instants: None (default) for the condition at the hold's end; a count of instants
            inside the hold at which the filter keeps its barrier and the lane's above the
            proven margin of [every_instant][lanekeep_env.model.every_instant], so that both
            stay >= 0 at every instant (model (3); on a curved road, its small-angle model,
            with `preview`; with `tyres`, the tyre model,
            [linear_every_instant][lanekeep_env.model.linear_every_instant]).
        gust: the disturbance the every-instant filter is given, a bound on a channel
            ([Gust][lanekeep_env.model.gusts.Gust]); none by default.
        rate: None (default), or the steering-rate limit (rad/s) the every-instant filter's
            commands respect, so that the lagged steering never turns faster
            ([rate_limit][lanekeep_env.model.rate_limit]).
        issf: None (default), or the input-to-state-safe term's gains for a disturbance of
            unknown bound ([Issf][lanekeep_env.model.issf.Issf]).
        preview: None (default), or how far ahead (s) the every-instant filter on a curved
            road previews the curvature ([preview][lanekeep_env.model.preview]).
        rate_invariant: whether the rate-aware filter also keeps the state in its proven
            invariant set ([rate_invariant][lanekeep_env.model.rate_invariant]); False by
            default.
        method: the barrier's functions, looked up from `barrier`; not an argument.
    """

    barrier: str
    params: Params
    hold: float | None
    u_max: float
    feedforward: str = "full"
    tyres: Tyres | None = None
    instants: int | None = None
    gust: gusts.Gust = gusts.NO_GUST
    rate: float | None = None
    issf: Issf | None = None
    preview: float | None = None
    rate_invariant: bool = False
    method: barriers.Method = field(init=False, repr=False, compare=False)
    """The barrier's functions, looked up once: a single env's step calls
    [apply][lanekeep_env.model.filter_design.FilterDesign.apply]."""
    linear: QuadraticFilter | None = field(init=False, repr=False, compare=False)
    """The tyre-model filter's closed forms, built once; None on model (3)."""
    linear_instants: LinearEveryInstant | None = field(init=False, repr=False, compare=False)
    """The tyre-model filter's every-instant form, built once; None without `instants`."""
    kept_in: InvariantSet | None = field(init=False, repr=False, compare=False)
    """The set `rate_invariant` keeps the state in, built once; None without the option."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", barriers.BARRIERS[self.barrier])
        linear = None
        if self.tyres is not None and not isinstance(self.tyres, Tyres):
            raise TypeError(f"tyres={self.tyres!r}: must be a Tyres (design_filter takes names)")
        self._check_every_instant()
        instants = None
        if self.tyres is not None:
            args = (self.barrier, self.params, self.tyres, self.u_max, self.hold)
            linear = tyre_lane.tyre_model_filter(*args)
            if self.instants is not None:
                hold = float(self.hold)  # type: ignore[arg-type]  # check_design: sampled
                car = (self.barrier, self.params, self.tyres, self.u_max)
                options = (self.instants, self.gust, self.rate, self.issf)
                instants = tyre_every_instant(*car, hold, *options)
        object.__setattr__(self, "linear", linear)
        object.__setattr__(self, "linear_instants", instants)

    def _check_every_instant(self) -> None:
        """The every-instant options of a design made here or read from JSON, checked as
        `design_filter` checks them."""
        who = "FilterDesign"
        if self.instants is not None:
            every_instant_checks.check_design(who, self.instants, self.sampled)
            if self.tyres is not None:
                beside = (self.preview, self.rate_invariant)
                every_instant_checks.check_tyre_options(who, *beside)
        if self.instants is not None or self.preview is not None:  # a straight road's has none
            curved = self.preview is not None
            check_preview(who, self.preview, self.instants, curved, self.feedforward)
        if self.gust != gusts.NO_GUST:
            gust = self.gust
            on_tyres = self.tyres is not None
            gusts.check_gust(
                who, self.barrier, gust.bound, gust.channel, self.instants, tyres=on_tyres
            )
        if self.rate is not None:
            rate_limit.check_rate(who, self.barrier, self.rate, self.instants, self.params)
        if self.rate_invariant is not False:  # a plain bool from here on (JSON writes it)
            limits = (self.rate, self.gust.bound, self.issf, self.preview)
            flag = check_rate_invariant(who, self.rate_invariant, *limits)
            object.__setattr__(self, "rate_invariant", flag)
        kept_in = self.invariant_set() if self.rate_invariant else None  # ValueError: no set
        object.__setattr__(self, "kept_in", kept_in)
        if self.issf is not None:
            robust = self.issf
            args = (robust.epsilon, robust.lam, robust.channel, self.instants, self.gust.bound)
            issf.check_issf(who, *args)
        if self.instants is not None and self.tyres is None:  # the tyre model's: when built
            hold = float(self.hold)  # type: ignore[arg-type]  # check_design: sampled
            value = barriers.BARRIERS[self.barrier].value
            every_instant_checks.check_hold(
                who, value, self.params, hold, self.instants, self.u_max, self.gust
            )

    @property
    def state_size(self) -> int:
        """The states the filter reads: 3 on model (3), 5 (with `v, r`) on the tyre model."""
        return 3 if self.tyres is None else 5

    @property
    def compiles(self) -> bool:
        """Whether `lanekeep_env.compiled` has the filter's kernels (model (3), the condition
        at the hold's end or the instant's); the tyre model's has its own module."""
        return self.linear is None and self.instants is None

    @property
    def compiles_every_instant(self) -> bool:
        """Whether `lanekeep_env.compiled.every_instant` has the every-instant filter: on
        model (3) on a straight road (no preview)."""
        return self.instants is not None and self.tyres is None and self.preview is None

    @property
    def sampled(self) -> bool:
        """Whether the filter is the sampled-data one (`hold` is a period, not None)."""
        return self.hold is not None

    def apply(
        self, state: Any, u_d: Scalar, s: Scalar = 0.0, rd: road.Road | None = None
    ) -> tuple[Scalar, safety.FilterOutput]:
        """`(barrier value, filter output)` for one state `(3,)` or a batch `(N, 3)`, at
        arc length `s` of the road `rd` (None: a straight road).

        Args:
            state: `[y_R, psi, e]` (m, rad, 1), shape `(3,)` or `(N, 3)`, as the filter reads
                it; with `tyres`, `[y_R, psi, e, v, r]` (`v` in m/s, `r` in rad/s), `(5,)` or
                `(N, 5)`.
            u_d: the nominal command `u = tan(delta_cmd)`, dimensionless: a float, or `(N,)`.
            s: the arc length of each car on the road, m (ignored on a straight road).
            rd: the road, or None for a straight one.

        Returns:
            `(h, out)`: the filter's own barrier at the state (dimensionless; on a curved road
                at `(y_R, psi, e - l kappa)`), and a `FilterOutput`
                (`lanekeep_env.model.safety`) with the command sent `u`, whether the filter
                changed it (`active`) and whether no admissible command met its condition
                (`singular`).
        """
        if self.linear_instants is not None:  # design_filter refuses a curved road for it
            return self.linear_instants.apply(state, u_d)
        if self.linear is not None:  # and for this one
            return self.linear.apply(state, u_d)
        if self.instants is not None:  # and for this one
            hold = float(self.hold)  # type: ignore[arg-type]  # design_filter: sampled
            args = (self.params, self.u_max, hold, self.instants, self.gust, self.rate, self.issf)
            ahead = self._ahead(state, s, rd)
            return every_instant.every_instant_command(
                self.method.value, state, u_d, *args, ahead, self.kept_in
            )
        if rd is None:
            return safety.filter_command(
                self.method, state, u_d, self.params, self.u_max, self.hold
            )
        return safety.road_filter_command(
            self.method, state, s, rd, u_d, self.params, self.u_max, self.hold, self.feedforward
        )

    def invariant_set(self) -> InvariantSet:
        """The set the rate-aware filter keeps the state in and serves, proven
        ([rate_invariant][lanekeep_env.model.rate_invariant]); a ValueError where the design
        has no rate limit."""
        if self.rate is None or self.instants is None or self.hold is None:
            raise ValueError("invariant_set: the design has no steer_rate_max and instants")
        args = (self.params, self.hold, self.instants, self.u_max, self.rate)
        return build_invariant_set(self.method.value, *args)

    def _ahead(self, state: Any, s: Scalar, rd: road.Road | None) -> RoadAhead | None:
        """The every-instant filter's road: None on a straight one; a ValueError where the
        design, made for a straight road, has no preview for a curved one."""
        if rd is None:
            if self.preview is not None:
                raise ValueError(
                    f"this design previews a curved road (preview={self.preview}): give apply "
                    "the road (rd=) and the arc length (s=)"
                )
            return None
        if self.preview is None:
            raise ValueError(
                "this every-instant design has no preview= and predicts a straight road: "
                "design it with road_curvature= and preview= for a curved one"
            )
        shape = np.shape(state)
        return ahead_on(rd, s, self.preview, self.params.V, shape[0] if len(shape) == 2 else None)
