"""The four CBF safety filters as Gymnasium ActionWrappers.

A filter is a barrier from `lanekeep_env.model.barriers` plus the shared min-norm filter of
`lanekeep_env.model.safety`. The agent's action is the nominal command ``u_d``; the wrapper reads
the state from the unwrapped env (what its sensors read: the true state, unless the env has
``obs_noise`` and the filter no ``true_state=True``), sends the filtered command on, and adds to
``info``:

* ``u_nominal``: the agent's command;
* ``u_filtered``: the command that was sent, inside the action space's bounds (as float64, so
  that rounding to float32 cannot eat into the guarantee);
* ``filter_active``: whether the filter changed the (saturated) nominal command;
* ``barrier``: the filter's own barrier at the state it read before the step (``info["h"]``
  is the env's, at the true state after it);
* ``singular``: no command within the steering limit met the CBF condition; the saturated
  command was sent, and the first time this happens the wrapper warns.

``sampled=True`` (the default) enforces the discrete condition ``B(x_{k+1}) >= exp(-gamma dt)
B(x_k)`` with the exact prediction of the hold of one control period, so ``B >= 0`` holds at every
update (see `lanekeep_env.model.safety`; between updates it was measured, README);
``sampled=False`` is the paper's continuous-time closed form (10)-(11) evaluated at each update.

On a curved road (the env's ``road=``) the filter works in the coordinates ``(y_R, psi,
e - l kappa)`` in which the curve's steering is taken out, keeps the car in the lane narrowed by
the road's curvature bound, and adds the lag-compensating feedforward ``l kappa + xi l
dkappa/dt`` (``feedforward="full"``, the default; ``"curvature"`` drops the ``xi`` term,
``"none"`` ignores the road). See docs/curved_roads.md.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env import compiled as jit
from lanekeep_env.core import checks
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import Params
from lanekeep_env.envs.env import LaneKeepLagEnv, lane_keep_car, validated_action
from lanekeep_env.model import barriers, design_json, safety
from lanekeep_env.model.design import BARRIER_NAMES, FilterDesign, design_filter
from lanekeep_env.model.vehicle import Tyres
from lanekeep_env.plant.options import RANDOMIZABLE
from wrappers import placement
from wrappers.arguments import (
    OPTIONS,
    channel_of,
    chassis_of,
    check_arguments,
    check_preview_for,
    check_rate_for,
    filter_tyres,
    given_design,
    given_type,
    options_given,
    singular_message,
    tyres_argument,
    warn_uncovered_car,
)

Action = NDArray[np.float32]


class SafetyFilter(gym.ActionWrapper[Action, Action, Action], gym.utils.RecordConstructorArgs):
    """Base class: filter the nominal command through the barrier named by ``barrier_name``.

    Args:
        env: a `LaneKeepLagEnv`, under no wrapper that may change its command or observation
            (`wrappers.placement`): the filter goes innermost.
        sampled: enforce the CBF condition over the hold (default) or at the instant (10)-(11).
        feedforward: on a curved road, what the filter knows of it: ``"full"``, ``"curvature"``
            or ``"none"`` (see above).
        margin: metres of lane, on each side, that the filter keeps free for what its model
            misses (a car that is not the model, a disturbance): ``h >= 0`` then keeps every
            corner at least ``margin`` inside the lane. 0 by default.
        true_state: filter on the true state; by default the filter reads what the sensors
            read, the state plus the env's ``obs_noise`` (the same as the true state without it).
        follow_car: redesign the filter at every reset for the episode's car (``randomize`` or
            a reset's ``params``); by default its model stays the env's, whatever the car.
        model: the model the filter is designed on, named as the env names it: ``"linear"``
            (default), the paper's
            model (3); or ``"dynamic"``, the dynamic single-track model with linear tyres
            (`lanekeep_env.model.tyre_lane`; LCCBF and BSCBF, straight roads), which reads the
            chassis ``(v, r)`` too and so needs an env of ``model="dynamic"``.
        tyres: the tyres of the dynamic filter's model, as the env's ``tyres=`` takes them
            (``"dry"``, ``"wet"``, a dict or a `Tyres`); by default the car's. Only with
            ``model="dynamic"``.
        instants: None (default) for the condition at the hold's end; a count, e.g. 16, for
            the filter that keeps its barrier and the lane's ``h`` >= 0 at every instant of
            the hold (`lanekeep_env.model.every_instant`: proven on model (3), and on the
            small-angle model of a curved road with ``preview``; with ``model="dynamic"``,
            `lanekeep_env.model.linear_every_instant`, proven on the tyre model; run in numpy).
        disturbance_bound: with ``instants``, the largest disturbance (m/s, or rad/s on the yaw
            rate) the filter withstands, held over each hold: LCCBF then keeps ``h_lc`` above
            a buffer that keeps the lane's ``h`` >= 0 whatever the disturbance within it
            (`lanekeep_env.model.gusts.buffer`); on the tyre model (``model="dynamic"``) LCCBF
            and BSCBF keep both barriers at every instant for every disturbance within it.
            0 by default.
        disturbance_channel: ``"lateral_velocity"`` or ``"yaw_rate"``; None (default): the
            channel of the car's own disturbance, the lateral velocity where it has none.
        steer_rate_max: with ``instants``, the car's steering-rate limit (rad/s): the filter
            sends only commands the lagged steering follows within it, so the limit never
            binds (`lanekeep_env.model.rate_limit`). None by default; not for the lag-free CBF.
        issf_epsilon: with ``instants``, ``eps_0`` of the tunable input-to-state-safe term for
            a disturbance of unknown bound on ``disturbance_channel``
            (`lanekeep_env.model.issf`); None by default. ``issf_lambda``: its ``lam`` (0).
        preview: with ``instants`` on a curved road (where they need it), how far ahead the
            filter previews the curvature, s (`lanekeep_env.model.preview`): its barrier
            reads the steering beyond the mean curvature of the next ``V preview`` metres,
            so that it turns before a curvature jump. None by default.
        rate_invariant: with ``steer_rate_max``, also keep the state in the set the filter
            provably never leaves and is never singular in
            (`lanekeep_env.model.rate_invariant`; ``self.design.invariant_set()``). False by
            default.
        design: a `FilterDesign` made beforehand (by
            ``design_filter``, or an evaluation cell's), or its JSON form
            (`lanekeep_env.model.design_json`, which the spec records), used as it is instead
            of designing one here: then ``sampled``, ``feedforward``, ``margin``,
            ``instants``, ``disturbance_bound``, ``disturbance_channel``, ``steer_rate_max``,
            ``issf_epsilon``, ``issf_lambda``, ``preview``, ``rate_invariant``, ``follow_car``
            and ``params`` are its own and
            may not be given. It must be this filter's barrier, for the car's control period
            and steering limit.
        **params: the filter's gains (``gamma`` and those of the subclass, Table I defaults) and
            any model symbol (``l, l_f, l_r, w, V, xi, y_max``) in which the filter's model differs
            from the car's, e.g. ``xi=0.2`` for a filter that assumes a shorter lag than the car's.
    """

    barrier_name: ClassVar[str]

    def __init__(
        self,
        env: gym.Env,
        *,
        sampled: bool = True,
        feedforward: str = "full",
        margin: float = 0.0,
        true_state: bool = False,
        follow_car: bool = False,
        model: str = "linear",
        tyres: Any = None,
        instants: int | None = None,
        disturbance_bound: float = 0.0,
        disturbance_channel: str | None = None,
        steer_rate_max: float | None = None,
        issf_epsilon: float | None = None,
        issf_lambda: float = 0.0,
        preview: float | None = None,
        rate_invariant: bool = False,
        design: FilterDesign | Mapping[str, Any] | None = None,
        **params: float,
    ) -> None:
        if not hasattr(type(self), "barrier_name"):
            raise TypeError(f"{type(self).__name__} names no barrier: use one of {list(FILTERS)}")
        check_arguments(type(self).__name__, self.barrier_name, params, OPTIONS)
        design_options: dict[str, Any] = {
            "sampled": sampled,
            "feedforward": feedforward,
            "margin": margin,
            "instants": instants,
            "disturbance_bound": disturbance_bound,
            "disturbance_channel": disturbance_channel,
            "steer_rate_max": steer_rate_max,
            "issf_epsilon": issf_epsilon,
            "issf_lambda": issf_lambda,
            "preview": preview,
            "rate_invariant": rate_invariant,
        }
        arguments: dict[str, Any] = {
            **design_options,
            "true_state": true_state,
            "follow_car": follow_car,
            "model": model,
            "tyres": tyres_argument(tyres),
            **params,
        }
        if design is not None:  # the spec rebuilds the filter with this very design, from JSON
            design = given_type(design, type(self).__name__)
            arguments["design"] = design_json.to_json(design)
        gym.utils.RecordConstructorArgs.__init__(self, **arguments)
        placement.check_place(env, type(self).__name__)
        super().__init__(env)
        self.car: LaneKeepLagEnv = lane_keep_car(env, type(self).__name__)
        self.true_state = checks.flag("true_state", true_state)
        self.follow_car = checks.flag("follow_car", follow_car)
        self._own_tyres = tyres is not None  # else the car's, which follow_car follows
        self._designed_for: Params | None = None  # the car the design is for
        self._options: dict[str, Any] = {
            "tyres": filter_tyres(type(self).__name__, model, tyres, self.car),
            "overrides": params,
            **design_options,
            "disturbance_channel": channel_of(disturbance_channel, self.car),
            "owner": type(self).__name__,
            "road_curvature": self.car.road_curvature,
        }
        if design is None:
            self.design = design_filter(*self._design_for(self.car.params), **self._options)
        else:
            given = options_given(self.follow_car, params, model, tyres, **design_options)
            self.design = given_design(
                design, type(self).__name__, self.barrier_name, self.car, given
            )
            self._designed_for = self.car.params
        check_rate_for(type(self).__name__, self.design, self.car)
        warn_uncovered_car(type(self).__name__, self.design, self.car, self.true_state)
        check_preview_for(type(self).__name__, self.design, self.car)
        self._warned_singular = False
        self._active = False  # whether the last command was changed, for render()
        self._compiled_for: tuple[Any, Any] = (None, None)  # a design and its compiled filter

    def _design_for(self, car: Params) -> tuple[str, Params, float, float]:
        """The positional arguments of `design_filter` for ``car``; called at the line
        that builds the filter, so that a LongPeriodWarning points there."""
        self._designed_for = car
        return self.barrier_name, car, self.car.dt, self.car.u_max

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Action, dict[str, Any]]:
        placement.check_place(self.env, type(self).__name__)  # rewired since?
        obs, info = self.env.reset(seed=seed, options=options)
        self._active = False
        if self.follow_car:
            tyres = self._episode_tyres()
            if self._designed_for is not self.car.car_params or tyres is not self._options["tyres"]:
                self._options["tyres"] = tyres
                self.design = self._episode_design()
        return obs, info

    def _episode_design(self) -> FilterDesign:
        """The filter redesigned for this episode's car (``follow_car``); a ValueError that
        names what the car drew (`RANDOMIZABLE`: its lag, speed, wheelbase and, on tyres,
        their stiffnesses) where its design is refused (a lag too short for the options,
        say). The next reset then designs again."""
        car, tyres = self.car.car_params, self._options["tyres"]
        try:
            return design_filter(*self._design_for(car), **self._options)
        except ValueError as error:
            self._designed_for = None
            drawn = [f"{n}={getattr(car, n):.4g}" for n in RANDOMIZABLE if hasattr(car, n)]
            if tyres is not None:
                drawn += [f"{n}={getattr(tyres, n):.4g}" for n in RANDOMIZABLE if hasattr(tyres, n)]
            said = f"follow_car=True, this episode's car ({', '.join(drawn)})"
            error.args = (f"{type(self).__name__} with {said}: {error}",)
            raise

    def _episode_tyres(self) -> Tyres | None:
        """The tyres of the filter's model this episode: its own, or the episode's car's."""
        if self._options["tyres"] is None or self._own_tyres:
            return self._options["tyres"]
        fleet = self.car.fleet
        assert fleet is not None  # filter_tyres checked it: a car with tyres has a fleet
        return fleet.tyres[0]

    def render(self) -> Any:
        """The env's frame, with the car coloured as corrected while this filter acts."""
        return self.car.frame(self._active)

    @property
    def params(self) -> Params:
        return self.design.params

    @property
    def method(self) -> barriers.Method:
        return self.design.method

    def decide(self, action: ArrayLike) -> tuple[float, Scalar, safety.FilterOutput]:
        """``(u_nominal, barrier, filter output)`` at the car's current state."""
        u_d = validated_action(action)
        car = self.car
        rd = car.road if car.course.curved else None
        state = car.state if self.true_state else car.measured
        if self.design.tyres is not None:  # the tyre model's filter reads the chassis too
            state = np.concatenate([state, chassis_of(car)[0]])
        elif rd is None and self.design.compiles and jit.numba is not None:
            h, out = self._compiled()(state, u_d)  # the same, compiled
            return u_d, h, out
        return (u_d, *self.design.apply(state, u_d, car.s, rd))

    def _compiled(self) -> Any:
        """`lanekeep_env.compiled.single_filter_of` the design, made again when it changes."""
        if self._compiled_for[0] is not self.design:
            self._compiled_for = (self.design, jit.single_filter_of(self.design))
        return self._compiled_for[1]

    def action(self, action: ArrayLike) -> NDArray[np.float64]:  # type: ignore[override]
        # float64, so that rounding to the action space's float32 cannot eat into the guarantee.
        return np.array([self.decide(action)[2].u])

    def step(self, action: ArrayLike) -> tuple[Action, SupportsFloat, bool, bool, dict[str, Any]]:
        u_d, barrier, out = self.decide(action)
        if out.singular and not self._warned_singular:
            self._warned_singular = True
            warnings.warn(
                singular_message(type(self).__name__, self.design, self.car, None),
                RuntimeWarning,
                stacklevel=2,
            )
        self._active = bool(out.active)  # reported in info, and coloured by render()
        obs, reward, terminated, truncated, info = self.env.step(np.array([out.u]))
        if self.car.render_mode == "human":  # the env drew the step: draw it as corrected
            self.car.frame(self._active)
        info["u_nominal"] = u_d
        info["u_filtered"] = out.u
        info["filter_active"] = out.active
        info["barrier"] = barrier
        info["singular"] = out.singular
        return obs, reward, terminated, truncated, info


class CBFFilter(SafetyFilter):
    """The lag-free CBF filter (16)-(17): the baseline of Fig. 2, unsafe under lag.

    Its model is the lag-free (2) whatever the car's lag, so it takes no ``xi``.
    """

    barrier_name = "cbf"


class LCCBFFilter(SafetyFilter):
    """The lag-compensating CBF filter (24)-(25): safe on S_lc ∩ S~ by Theorem 2."""

    barrier_name = "lccbf"


class BSCBFFilter(SafetyFilter):
    """The backstepping CBF filter from (26)-(27), with gains ``mu, k_y, k_psi``."""

    barrier_name = "bscbf"


class HOCBFFilter(SafetyFilter):
    """The high-order CBF filter from (28)-(29), with gain ``gamma_ho``; singular by (30)-(31)."""

    barrier_name = "hocbf"


FILTERS: dict[str, type[SafetyFilter]] = {
    cls.barrier_name: cls for cls in (CBFFilter, LCCBFFilter, BSCBFFilter, HOCBFFilter)
}
assert tuple(FILTERS) == BARRIER_NAMES, "a filter class for each barrier of the registry"
"""The filters by name: ``cbf``, ``lccbf``, ``bscbf``, ``hocbf``."""
