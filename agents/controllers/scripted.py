"""Scripted nominal commands with stable-baselines3's ``predict``, and the registry of them all.

``predict`` takes one observation ``(3,)`` or a batch ``(N, 3)``. Time-dependent policies count
steps in the recurrent ``state`` that ``predict`` returns, as stable-baselines3's recurrent
policies carry theirs; pass it back on the next call, or ``None`` at the start of an episode.

A controller with a static ``command(gains, step, y, psi)`` and ``gains`` is a pure function of
the step and the observation: ``predict`` calls it, and the fused evaluation compiles it (with
its static ``feedforward(gains, kappa, kappa_slope)`` on a curved road, if it observes the road).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from agents.controllers.linear import LinearController
from agents.controllers.rollout import Policy
from lanekeep_env.core.ops import Scalar

BANG_BANG_HALF_PERIOD = 0.5
"""Seconds between the switches of the ``bangbang`` controller, unless its name gives them."""


def _like(observation: ArrayLike, values: Any) -> NDArray[np.float32]:
    """Actions shaped for ``observation``: ``(1,)`` for one, ``(N, 1)`` for a batch."""
    return np.broadcast_to(values, np.shape(observation)[:-1]).astype(np.float32)[..., None]


def switching(gains: tuple[float, float], step: Scalar, y: Scalar, psi: Scalar) -> Scalar:
    """``gains[0]``, its sign switched every ``gains[1]`` steps (never for ``inf``): the law of
    `ConstantCommand` and `BangBang` both, so that the fused evaluation compiles one loop for
    the two (a constant is exactly ``u * 1.0``)."""
    return gains[0] * (1.0 - 2.0 * ((step // gains[1]) % 2))  # no branch: it compiles


class ConstantCommand:
    """Always command ``u``: at ``u = ±u_max``, constant full lock, a worst case for a filter."""

    def __init__(self, u: float) -> None:
        self.u = float(u)
        self.gains = (self.u, math.inf)  # `switching` that never switches

    command = staticmethod(switching)

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        return _like(observation, self.command(self.gains, 0, 0.0, 0.0)), None


class BangBang:
    """Full lock ``+u`` for ``half_period`` steps, then ``-u`` as long, and so on."""

    def __init__(self, u: float, half_period: int) -> None:
        if isinstance(half_period, bool) or int(half_period) != half_period or half_period < 1:
            raise ValueError(f"half_period={half_period!r}: must be a whole number of steps >= 1")
        self.u, self.half_period = float(u), int(half_period)
        self.gains = (self.u, float(self.half_period))

    command = staticmethod(switching)

    def predict(
        self,
        observation: ArrayLike,
        state: int | None = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], int]:
        step = 0 if state is None else int(state)
        return _like(observation, self.command(self.gains, step, 0.0, 0.0)), step + 1


class RandomPolicy:
    """Commands drawn uniformly from ``[-u_max, u_max]`` at every step, from its own generator."""

    def __init__(self, u_max: float, seed: int | None = None) -> None:
        self.u_max = float(u_max)
        self.rng = np.random.default_rng(seed)

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        draws = self.rng.uniform(-self.u_max, self.u_max, size=np.shape(observation)[:-1])
        return _like(observation, draws), None


def _number(name: str, arg: str) -> float:
    try:
        return float(arg)
    except ValueError:
        raise ValueError(f"controller {name}:{arg}: {arg!r} is not a number") from None


def _linear(arg: str | None, u_max: float, dt: float, seed: int) -> Policy:
    _no_argument("linear", arg)
    return LinearController()


def _random(arg: str | None, u_max: float, dt: float, seed: int) -> Policy:
    _no_argument("random", arg)
    return RandomPolicy(u_max, seed)


def _limit(arg: str | None, u_max: float, dt: float, seed: int) -> Policy:
    fraction = 1.0 if arg is None else _number("limit", arg)
    if not -1.0 <= fraction <= 1.0:
        raise ValueError(f"controller limit:{arg}: the fraction of full lock must be in [-1, 1]")
    return ConstantCommand(fraction * u_max)


def _bang_bang(arg: str | None, u_max: float, dt: float, seed: int) -> Policy:
    seconds = BANG_BANG_HALF_PERIOD if arg is None else _number("bangbang", arg)
    if not 0.0 < seconds < float("inf"):
        raise ValueError(f"controller bangbang:{arg}: the half period must be > 0 s")
    return BangBang(u_max, max(1, round(seconds / dt)))


def _no_argument(name: str, arg: str | None) -> None:
    if arg is not None:
        raise ValueError(f"controller {name}:{arg}: {name} takes no argument")


CONTROLLERS: dict[str, Callable[[str | None, float, float, int], Policy]] = {
    "linear": _linear,
    "random": _random,
    "limit": _limit,
    "bangbang": _bang_bang,
}
"""Named controllers, each ``name`` or ``name:argument``: ``linear`` (4); ``random``, uniform
commands; ``limit[:f]``, constant ``f`` times full lock (default 1, full lock left; -1 right);
``bangbang[:T]``, full lock switching sides every ``T`` s (default 0.5)."""


def make_controller(spec: str, u_max: float, dt: float, seed: int = 0) -> Policy:
    """The controller named ``spec`` (see `CONTROLLERS`) for steering limit ``u_max``,
    control period ``dt`` and random seed ``seed``."""
    if not isinstance(spec, str):
        raise TypeError(f"controller={spec!r}: must be a name, one of {tuple(CONTROLLERS)}")
    name, colon, arg = spec.partition(":")
    if name not in CONTROLLERS:
        raise ValueError(
            f"controller={spec!r}: must be one of {tuple(CONTROLLERS)}, a .zip or module:Class"
        )
    return CONTROLLERS[name](arg if colon else None, u_max, dt, seed)
