"""The ``track`` task on the vector env (`agents.rl.tasks` describes the task), apart from the
single env's so that importing that one does not import the vector env."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.rl.tasks import (
    PREVIEW,
    draw_targets,
    reference,
    tracking_observation,
    tracking_reward,
    tracking_space,
)
from lanekeep_env.envs.vector import lane_keep_cars


class VectorTrackTask(gym.vector.VectorWrapper):
    """The ``track`` task on the vector env, for evaluation (autoreset ``"Disabled"``)."""

    def __init__(self, env: gym.vector.VectorEnv, seed: int = 0) -> None:
        super().__init__(env)
        self.single_observation_space = tracking_space(env.single_observation_space)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, env.num_envs
        )
        self.car = lane_keep_cars(env, "VectorTrackTask")
        self.rng = np.random.default_rng(seed)
        self.targets = np.zeros((env.num_envs, 1))

    def reset(self, **kwargs: Any) -> tuple[NDArray[np.float32], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.targets = draw_targets(self.rng, self.car.state[:, 0], self.car.time_limit)
        return self._observation(obs), info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, _, terminated, truncated, info = self.env.step(actions)
        y_ref = reference(self.car.steps * self.car.dt, self.targets)
        info["y_ref"] = y_ref
        info["tracking_error"] = np.abs(self.car.state[:, 0] - y_ref)
        reward = tracking_reward(self.car.state[:, 0], y_ref, info, self.car.params.y_max)
        return self._observation(obs), reward, terminated, truncated, info

    def _observation(self, obs: NDArray) -> NDArray[np.float32]:
        t = self.car.steps * self.car.dt
        return tracking_observation(
            obs, reference(t, self.targets), reference(t + PREVIEW, self.targets)
        )
