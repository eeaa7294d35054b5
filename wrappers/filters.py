"""The four CBF safety filters as Gymnasium ActionWrappers.

A filter is a barrier from :mod:`lanekeep_env.barriers` plus the shared min-norm filter of
:mod:`lanekeep_env.safety`. The agent's action is the nominal command ``u_d``; the wrapper reads
the true state from the unwrapped env, sends the filtered command on, and adds to ``info``:

* ``u_nominal``: the agent's command;
* ``u_filtered``: the command that was sent, inside the action space's bounds (as float64, so
  that rounding to float32 cannot eat into the guarantee);
* ``filter_active``: whether the filter changed the (saturated) nominal command;
* ``barrier``: the filter's own barrier at the state before the step;
* ``singular``: no command within the steering limit met the CBF condition; the saturated
  command was sent, and the first time this happens the wrapper warns.

``sampled=True`` (the default) enforces the CBF condition over the whole zero-order hold of one
control period, which keeps the guarantee under sampling (see :mod:`lanekeep_env.safety`);
``sampled=False`` is the paper's continuous-time closed form (10)-(11) evaluated at each update.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env import barriers, safety
from lanekeep_env.env import LaneKeepLagEnv, validated_action
from lanekeep_env.params import MODEL_FIELDS, Params

Action = NDArray[np.float32]


@dataclass(frozen=True)
class Design:
    """What a filter computes, apart from any env: barrier, parameters, update rule, limit."""

    method: barriers.Method
    params: Params
    hold: float | None  # the control period for the sampled filter, None for (10)-(11)
    u_max: float

    @property
    def sampled(self) -> bool:
        return self.hold is not None

    def apply(self, state: Any, u_d: Any) -> tuple[Any, safety.FilterOutput]:
        """``(barrier, filter output)`` for one state or a batch."""
        return safety.filter_command(self.method, state, u_d, self.params, self.u_max, self.hold)


class SafetyFilter(gym.ActionWrapper[Action, Action, Action]):
    """Base class: filter the nominal command through the barrier named by ``barrier_name``.

    Args:
        env: an env whose unwrapped env is a :class:`~lanekeep_env.LaneKeepLagEnv`.
        sampled: enforce the CBF condition over the hold (default) or at the instant (10)-(11).
        **params: the filter's gains (``gamma`` and those of the subclass, Table I defaults) and
            any model symbol (``l, l_f, l_r, w, V, xi, y_max``) in which the filter's model differs
            from the car's, e.g. ``xi=0.2`` for a filter that assumes a shorter lag than the car's.
    """

    barrier_name: ClassVar[str]
    gains: ClassVar[tuple[str, ...]] = ("gamma",)
    model_fields: ClassVar[tuple[str, ...]] = MODEL_FIELDS
    fixed: ClassVar[dict[str, float]] = {}
    """Model symbols that the filter's own model pins, whatever the car's."""
    needs_lag: ClassVar[bool] = False
    """Whether the barrier's Lie derivatives divide by ``xi``."""

    def __init__(self, env: gym.Env, *, sampled: bool = True, **params: float) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, LaneKeepLagEnv):
            raise TypeError(f"{type(self).__name__} needs a LaneKeepLag env, got {env.unwrapped}")
        self.car: LaneKeepLagEnv = env.unwrapped
        self.design = self.design_for(self.car, sampled, params)
        self._warned_singular = False

    @property
    def params(self) -> Params:
        return self.design.params

    @property
    def method(self) -> barriers.Method:
        return self.design.method

    @classmethod
    def design_for(cls, car: Any, sampled: bool, params: dict[str, float]) -> Design:
        """The filter's :class:`Design` for a car (single or vector env) with ``params``."""
        unknown = sorted(set(params) - set(cls.gains) - set(cls.model_fields))
        if unknown:
            raise TypeError(
                f"{cls.__name__} got unknown parameters {unknown}; it takes "
                f"{list(cls.gains)} and the model symbols {list(cls.model_fields)}"
            )
        own = dataclasses.replace(car.params, **cls.fixed, **params)
        if own == car.params:  # share it, and with it the memo of its per-period constants
            own = car.params
        if cls.needs_lag and own.xi <= 0:
            raise ValueError(
                f"xi={own.xi}: {cls.__name__} divides by the lag and needs xi > 0; "
                "use CBFFilter or LCCBFFilter for the lag-free model"
            )
        method = barriers.BARRIERS[cls.barrier_name]
        if sampled and not safety.hold(method.value, own, car.dt).curvature < 0:
            raise ValueError(
                f"{cls.__name__}: the barrier one hold ahead is not concave in u at "
                f"dt={car.dt}; use sampled=False"
            )
        return Design(method, own, car.dt if sampled else None, car.u_max)

    def decide(self, action: ArrayLike) -> tuple[float, float, safety.FilterOutput]:
        """``(u_nominal, barrier, filter output)`` at the car's current state."""
        u_d = validated_action(action)
        return (u_d, *self.design.apply(self.car.state, u_d))

    def action(self, action: ArrayLike) -> NDArray[np.float64]:
        # float64, so that rounding to the action space's float32 cannot eat into the guarantee.
        return np.array([self.decide(action)[2].u])

    def step(self, action: ArrayLike) -> tuple[Action, float, bool, bool, dict[str, Any]]:
        u_d, barrier, out = self.decide(action)
        if out.singular and not self._warned_singular:
            self._warned_singular = True
            warnings.warn(
                f"{type(self).__name__}: no command within the steering limit meets the CBF "
                f"condition at state {self.car.state.tolist()}; sending the saturated command",
                RuntimeWarning,
                stacklevel=2,
            )
        self.car.filter_active = bool(out.active)  # the renderer colours the car by it
        obs, reward, terminated, truncated, info = self.env.step(np.array([out.u]))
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
    model_fields = tuple(f for f in MODEL_FIELDS if f != "xi")
    fixed: ClassVar[dict[str, float]] = {"xi": 0.0}


class LCCBFFilter(SafetyFilter):
    """The lag-compensating CBF filter (24)-(25): safe on S_lc ∩ S~ by Theorem 2."""

    barrier_name = "lccbf"


class BSCBFFilter(SafetyFilter):
    """The backstepping CBF filter from (26)-(27), with gains ``mu, k_y, k_psi``."""

    barrier_name = "bscbf"
    needs_lag = True
    gains = ("gamma", "mu", "k_y", "k_psi")


class HOCBFFilter(SafetyFilter):
    """The high-order CBF filter from (28)-(29), with gain ``gamma_ho``; singular by (30)-(31)."""

    barrier_name = "hocbf"
    needs_lag = True
    gains = ("gamma", "gamma_ho")


FILTERS: dict[str, type[SafetyFilter]] = {
    cls.barrier_name: cls for cls in (CBFFilter, LCCBFFilter, BSCBFFilter, HOCBFFilter)
}
"""The filters by name: ``cbf``, ``lccbf``, ``bscbf``, ``hocbf``."""
