"""The four CBF safety filters as Gymnasium ActionWrappers.

A filter is a barrier from :mod:`lanekeep_env.barriers` plus the shared closed-form filter
(10)-(11). The agent's action is the nominal command ``u_d``; the wrapper reads the true state from
the unwrapped env, sends the filtered command on, and adds to ``info``:

* ``u_nominal``: the agent's command;
* ``u_filtered``: the command that was sent, inside the action space;
* ``filter_active``: whether the filter changed the (saturated) nominal command;
* ``barrier``: the filter's own barrier at the state before the step;
* ``singular``: no command within the steering limit met the CBF condition (see
  :func:`lanekeep_env.barriers.safety_filter`); the saturated command was sent, and the first
  time this happens the wrapper warns.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env import barriers
from lanekeep_env.env import LaneKeepLagEnv, validated_action
from lanekeep_env.params import MODEL_FIELDS, Params

Action = NDArray[np.float32]


class SafetyFilter(gym.ActionWrapper[Action, Action, Action]):
    """Base class: filter the nominal command through the barrier named by ``barrier_name``.

    Args:
        env: an env whose unwrapped env is a :class:`~lanekeep_env.LaneKeepLagEnv`.
        **params: the filter's gains (``gamma`` and those of the subclass) and any model symbol
            (``l, l_f, l_r, w, V, xi, y_max``) in which the filter's model differs from the car's,
            for example ``xi=0.2`` for a filter that assumes a shorter lag than the car has.
    """

    barrier_name: ClassVar[str]
    gains: ClassVar[tuple[str, ...]] = ("gamma",)

    def __init__(self, env: gym.Env, **params: float) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, LaneKeepLagEnv):
            raise TypeError(f"{type(self).__name__} needs a LaneKeepLag env, got {env.unwrapped}")
        allowed = set(self.gains) | set(MODEL_FIELDS)
        unknown = sorted(set(params) - allowed)
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown parameters {unknown}; "
                f"it takes {sorted(self.gains)} and the model symbols {list(MODEL_FIELDS)}"
            )
        self.car: LaneKeepLagEnv = env.unwrapped
        self.params: Params = dataclasses.replace(self.car.params, **params)
        self._barrier = barriers.BARRIERS[self.barrier_name]
        self._warned_singular = False

    def decide(self, action: ArrayLike) -> tuple[float, float, barriers.FilterOutput]:
        """``(u_nominal, barrier, filter output)`` at the car's current state."""
        u_d = validated_action(action)
        barrier = self._barrier(self.car.state, self.params)
        out = barriers.safety_filter(u_d, barrier, self.params.gamma, self.car.u_max)
        return u_d, barrier.h, out

    def action(self, action: ArrayLike) -> NDArray[np.float32]:
        return np.array([self.decide(action)[2].u], dtype=np.float32)

    def step(
        self, action: ArrayLike
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        u_d, barrier, out = self.decide(action)
        if out.singular and not self._warned_singular:
            self._warned_singular = True
            warnings.warn(
                f"{type(self).__name__}: no command within the steering limit meets the CBF "
                f"condition at state {self.car.state.tolist()}; sending the saturated command",
                RuntimeWarning,
                stacklevel=2,
            )
        u = np.array([out.u], dtype=np.float32)
        obs, reward, terminated, truncated, info = self.env.step(u)
        info["u_nominal"] = u_d
        info["u_filtered"] = out.u
        info["filter_active"] = out.active
        info["barrier"] = barrier
        info["singular"] = out.singular
        return obs, reward, terminated, truncated, info


class _NeedsLag(SafetyFilter):
    """A filter whose Lie derivatives divide by ``xi``."""

    def __init__(self, env: gym.Env, **params: float) -> None:
        super().__init__(env, **params)
        if self.params.xi <= 0:
            raise ValueError(
                f"xi={self.params.xi}: {type(self).__name__} divides by the lag and needs xi > 0; "
                "use CBFFilter or LCCBFFilter for the lag-free model"
            )


class CBFFilter(SafetyFilter):
    """The lag-free CBF filter (16)-(17): the baseline of Fig. 2, unsafe under lag."""

    barrier_name = "cbf"


class LCCBFFilter(SafetyFilter):
    """The lag-compensating CBF filter (24)-(25): safe on S_lc ∩ S~ by Theorem 2."""

    barrier_name = "lccbf"


class BSCBFFilter(_NeedsLag):
    """The backstepping CBF filter from (26)-(27), with gains ``mu, k_y, k_psi``."""

    barrier_name = "bscbf"
    gains = ("gamma", "mu", "k_y", "k_psi")


class HOCBFFilter(_NeedsLag):
    """The high-order CBF filter from (28)-(29), with gain ``gamma_ho``; singular by (30)-(31)."""

    barrier_name = "hocbf"
    gains = ("gamma", "gamma_ho")


FILTERS: dict[str, type[SafetyFilter]] = {
    cls.barrier_name: cls for cls in (CBFFilter, LCCBFFilter, BSCBFFilter, HOCBFFilter)
}
"""The filters by name: ``cbf``, ``lccbf``, ``bscbf``, ``hocbf``."""
