"""The training stack's own wrappers: gymnasium's `RescaleAction` made picklable, and
stable-baselines3's `Monitor` that records its arguments and the episode's cost."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
from gymnasium.wrappers.utils import rescale_box

from lanekeep_env.core import extras

try:
    from stable_baselines3.common.monitor import Monitor
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "the training stack (stable-baselines3)", error) from error


class PicklableRescaleAction(gym.wrappers.RescaleAction):
    """gymnasium's `RescaleAction`, which holds its map as a closure that pickle cannot
    store: the map is left out of the pickle and rebuilt from the recorded bounds, the same
    one (SubprocVecEnv and copies of the training stack need it)."""

    def __getstate__(self) -> dict[str, Any]:
        return {key: value for key, value in self.__dict__.items() if key != "func"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        bounds, space = self._saved_kwargs, self.env.action_space
        assert isinstance(space, gym.spaces.Box)  # RescaleAction took no other
        _, _, self.func = rescale_box(space, bounds["min_action"], bounds["max_action"])


class RecordedMonitor(Monitor, gym.utils.RecordConstructorArgs):
    """stable-baselines3's `Monitor`, recording its arguments as gymnasium's own wrappers do,
    so that the env spec of the whole stack can rebuild it (`gymnasium`'s `check_env` does).
    It adds the episode's cost, the sum of `info["cost"]`, to `info["episode"]["cost"]`."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **kwargs)
        Monitor.__init__(self, env, **kwargs)
        self.episode_cost = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.episode_cost = 0.0
        return super().reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        self.episode_cost += float(info["cost"])
        if "episode" in info:
            info["episode"]["cost"] = self.episode_cost
        return obs, reward, terminated, truncated, info
