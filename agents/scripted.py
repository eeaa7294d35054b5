"""Scripted nominal commands with stable-baselines3's ``predict``: random and worst cases.

``predict`` takes one observation ``(3,)`` or a batch ``(N, 3)``. Time-dependent policies count
steps in the recurrent ``state`` that ``predict`` returns, as stable-baselines3's recurrent
policies carry theirs; pass it back on the next call, or ``None`` at the start of an episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _like(observation: ArrayLike, values: NDArray[np.float64]) -> NDArray[np.float32]:
    """Actions shaped for ``observation``: ``(1,)`` for one, ``(N, 1)`` for a batch."""
    return np.broadcast_to(values, np.shape(observation)[:-1]).astype(np.float32)[..., None]


class ConstantCommand:
    """Always command ``u``: at ``u = ±u_max``, constant full lock, a worst case for a filter."""

    def __init__(self, u: float) -> None:
        self.u = float(u)

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], None]:
        return _like(observation, np.asarray(self.u)), None


class BangBang:
    """Full lock ``+u`` for ``half_period`` steps, then ``-u`` as long, and so on."""

    def __init__(self, u: float, half_period: int) -> None:
        if half_period < 1:
            raise ValueError(f"half_period={half_period}: must be >= 1 step")
        self.u, self.half_period = float(u), int(half_period)

    def command(self, step: int) -> float:
        return self.u if (step // self.half_period) % 2 == 0 else -self.u

    def predict(
        self,
        observation: ArrayLike,
        state: int | None = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], int]:
        step = 0 if state is None else int(state)
        return _like(observation, np.asarray(self.command(step))), step + 1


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
