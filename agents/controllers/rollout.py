"""Run one episode of a policy and record what a figure or a table needs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.envs.env import lane_keep_car


class Policy(Protocol):
    """Anything with stable-baselines3's ``predict``: a trained model or a scripted controller."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]: ...


@dataclass
class Trajectory:
    """One episode: ``states`` has one row more than the per-step arrays."""

    states: NDArray[np.float64]
    u_nominal: NDArray[np.float64]
    u_sent: NDArray[np.float64]
    barrier: NDArray[np.float64]
    h: NDArray[np.float64]
    margin: NDArray[np.float64]
    singular: bool
    violated: bool
    dt: float

    @property
    def times(self) -> NDArray[np.float64]:
        return self.dt * np.arange(len(self.states), dtype=np.float64)

    @property
    def steering_deg(self) -> NDArray[np.float64]:
        """The actual steering angle delta = arctan(e), in degrees, at every state."""
        return np.degrees(np.arctan(self.states[:, 2]))


def rollout(
    policy: Policy, env: gym.Env, state: ArrayLike | None = None, seed: int | None = None
) -> Trajectory:
    """Drive ``env`` with ``policy`` from ``state`` (or a seeded draw) until the episode ends."""
    options = None if state is None else {"state": state}
    obs, info = env.reset(seed=seed, options=options)
    car = lane_keep_car(env, "rollout")
    states, h, margin = [car.state.copy()], [info["h"]], [info["margin"]]
    nominal, sent, barrier = [], [], []
    singular = violated = False
    done = False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        states.append(car.state.copy())
        h.append(info["h"])
        margin.append(info["margin"])
        nominal.append(info.get("u_nominal", float(np.asarray(action).reshape(-1)[0])))
        sent.append(info["u"])
        barrier.append(info.get("barrier", np.nan))
        singular |= bool(info.get("singular", False))
        violated |= info["violation"]
    return Trajectory(
        np.array(states),
        np.array(nominal),
        np.array(sent),
        np.array(barrier),
        np.array(h),
        np.array(margin),
        singular,
        violated,
        car.dt,
    )
