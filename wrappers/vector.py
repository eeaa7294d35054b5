"""The four safety filters for the vector env, as Gymnasium VectorActionWrappers.

They take the single-env filters' arguments but ``follow_car``: a vector filter's model is one
for all cars (give it the model symbols in which it differs from the env's, e.g. ``xi=0.4``).

``wrappers.vector.LCCBFFilter(gymnasium.make_vec("LaneKeepLag-v0", num_envs=N))`` filters all N
nominal commands at once with the same `FilterDesign` as the
single-env filter, and adds the same info keys as arrays, each with its ``_key`` mask. Envs that
autoreset on this step ignore their command, so their filter keys are masked out. With numba
installed (the ``fast`` extra) the filter runs the same pure functions compiled, car by car, on
the threads `lanekeep_env.compiled.kernel_threads` allows
(`lanekeep_env.compiled.batch_filter`; on a curved road `batch_road_filter`; a filter of
``model="dynamic"``, which reads the chassis too,
`lanekeep_env.compiled.quadratic.batch_quadratic_filter`); ``compiled=False``
keeps it in numpy, and so does ``instants=`` (the every-instant filter), which has no kernel.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env import compiled as jit
from lanekeep_env.compiled.quadratic import batch_quadratic_filter
from lanekeep_env.core import checks
from lanekeep_env.core.checks import validated_actions
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv, lane_keep_cars
from lanekeep_env.model import safety
from lanekeep_env.model.design import BARRIER_NAMES, FilterDesign, design_filter
from wrappers import arguments, filters, placement

FILTER_KEYS = ("u_nominal", "u_filtered", "filter_active", "barrier", "singular")


class VectorSafetyFilter(gym.vector.VectorActionWrapper):
    """Base class: the vector counterpart of `SafetyFilter` ``single``."""

    single: ClassVar[type[filters.SafetyFilter]]

    def __init__(
        self,
        env: gym.vector.VectorEnv,
        *,
        sampled: bool = True,
        compiled: bool | None = None,
        feedforward: str = "full",
        margin: float = 0.0,
        true_state: bool = False,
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
        if not hasattr(type(self), "single"):
            raise TypeError(f"{type(self).__name__} names no filter: use one of {list(FILTERS)}")
        options = (*(o for o in arguments.OPTIONS if o != "follow_car"), "compiled")
        if "follow_car" in params:
            raise TypeError(
                f"{type(self).__name__}: a vector filter has one model for all cars "
                "and takes no follow_car; give it the model symbols it assumes"
            )
        placement.check_place(env, type(self).__name__, vector=True)
        arguments.check_arguments(type(self).__name__, self.single.barrier_name, params, options)
        super().__init__(env)
        self.car: LaneKeepLagVectorEnv = lane_keep_cars(env, type(self).__name__)
        own_tyres = arguments.filter_tyres(type(self).__name__, model, tyres, self.car)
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
        if design is not None:
            given = arguments.options_given(None, params, model, tyres, **design_options)
            self.design = arguments.given_design(
                design, type(self).__name__, self.single.barrier_name, self.car, given
            )
        else:  # here, so that a LongPeriodWarning points at the line that built the filter
            self.design = design_filter(
                self.single.barrier_name,
                self.car.params,
                self.car.dt,
                self.car.u_max,
                owner=type(self).__name__,
                overrides=params,
                road_curvature=self.car.road_curvature,
                tyres=own_tyres,
                **{
                    **design_options,
                    "disturbance_channel": arguments.channel_of(disturbance_channel, self.car),
                },
            )
        arguments.check_rate_for(type(self).__name__, self.design, self.car)
        arguments.warn_uncovered_car(type(self).__name__, self.design, self.car, true_state)
        arguments.check_preview_for(type(self).__name__, self.design, self.car)
        if compiled is not None:
            checks.flag("compiled", compiled)
        if compiled and self.design.instants is not None:  # whether numba is there or not
            raise ValueError(f"{type(self).__name__}: instants= runs in numpy; give no compiled=")
        if compiled and jit.numba is None:
            raise ImportError("compiled=True needs numba: pip install 'lanekeep-lag[fast]'")
        self.compiled = jit.numba is not None if compiled is None else bool(compiled)
        self.compiled &= self.design.instants is None
        self._compiled_on_road = self.design.linear is None and self.design.feedforward != "none"
        """Whether a curved road's filter has a compiled kernel (`compiled.batch_road_filter`;
        a filter that knows no road is the straight one)."""
        self.true_state = checks.flag("true_state", true_state)
        self._warned_singular = False
        self._active = np.zeros(self.num_envs, dtype=bool)  # the last step's, for render()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        placement.check_place(self.env, type(self).__name__, vector=True)
        return self.env.reset(seed=seed, options=options)

    def render(self) -> Any:
        """The first car's frame, coloured as corrected while this filter acts on it."""
        return self.car.frame(bool(self._active[0]))

    def decide(self, actions: ArrayLike) -> tuple[NDArray[np.float64], Any, safety.FilterOutput]:
        """``(u_nominal, barrier, filter output)`` for every car."""
        u_d = validated_actions(actions, self.num_envs)
        state = self.car.state if self.true_state else self.car.measured
        if self.car.course.curved:
            s, rd = self.car.s, self.car.road
            if self.compiled and self._compiled_on_road:  # the same functions, compiled
                return (u_d, *jit.batch_road_filter(self.design, state, s, rd, u_d))
            return (u_d, *self.design.apply(state, u_d, s, rd))
        if self.design.linear is not None:  # the tyre model's filter reads the chassis too
            z = np.hstack([state, arguments.chassis_of(self.car)])
            if self.compiled:  # its componentwise math, compiled: the same numbers
                return (u_d, *batch_quadratic_filter(self.design.linear, z, u_d))
            return (u_d, *self.design.apply(z, u_d))
        if self.compiled:  # the same functions, compiled and run car by car in parallel
            return (u_d, *jit.batch_filter(self.design, state, u_d))
        return (u_d, *self.design.apply(state, u_d))

    def actions(self, actions: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(self.decide(actions)[2].u)[:, None]

    def step(self, actions: ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        u_d, barrier, out = self.decide(actions)
        live = ~self.car.pending_reset  # the rest restart this step and ignore their command
        if not self._warned_singular and (out.singular & live).any():
            self._warned_singular = True
            first = int(np.flatnonzero(out.singular & live)[0])
            warnings.warn(
                arguments.singular_message(type(self).__name__, self.design, self.car, first),
                RuntimeWarning,
                stacklevel=2,
            )
        self._active = np.asarray(out.active)  # reported in info, and coloured by render()
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(out.u)[:, None])
        if self.car.render_mode == "human":  # the env drew the step: draw it as corrected
            self.car.frame(bool(self._active[0]))
        for key, value in zip(
            FILTER_KEYS, (u_d, out.u, out.active, barrier, out.singular), strict=True
        ):
            info[key], info[f"_{key}"] = value, live
        return obs, reward, terminated, truncated, info


class CBFFilter(VectorSafetyFilter):
    """`wrappers.filters.CBFFilter` for a vector env."""

    single = filters.CBFFilter


class LCCBFFilter(VectorSafetyFilter):
    """`wrappers.filters.LCCBFFilter` for a vector env."""

    single = filters.LCCBFFilter


class BSCBFFilter(VectorSafetyFilter):
    """`wrappers.filters.BSCBFFilter` for a vector env."""

    single = filters.BSCBFFilter


class HOCBFFilter(VectorSafetyFilter):
    """`wrappers.filters.HOCBFFilter` for a vector env."""

    single = filters.HOCBFFilter


FILTERS: dict[str, type[VectorSafetyFilter]] = {
    cls.single.barrier_name: cls for cls in (CBFFilter, LCCBFFilter, BSCBFFilter, HOCBFFilter)
}
assert tuple(FILTERS) == BARRIER_NAMES, "a vector filter class for each barrier of the registry"
"""The vector filters by name: ``cbf``, ``lccbf``, ``bscbf``, ``hocbf``."""
