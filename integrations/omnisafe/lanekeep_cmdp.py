"""LaneKeepLag's ``track`` task as an OmniSafe CMDP (omnisafe 0.5.0, in its own environment).

Importing this module registers ``LaneKeepLagTrack-v0`` (no filter) and
``LaneKeepLagTrackLCCBF-v0`` (under the sampled LCCBF) with OmniSafe. Each is the project's
training stack less stable-baselines3's ``Monitor``: LaneKeepLag-v0 with the task's defaults
(`agents.rl.tasks.TASK_DEFAULTS`), the filter, `agents.rl.tasks.TrackTask`, and actions in
``[-1, 1]`` rescaled to ``u = a u_max`` after clipping, as stable-baselines3 clips a Gaussian
sample. The cost is ``info["cost"]``, 1 at a step whose box leaves the lane. OmniSafe's
``AutoReset`` resets an ended episode; the env truncates itself at its time limit.

OmniSafe 0.5 passes ``env_cfgs`` to PPOLag alone, so the settings travel in the env id.
`TALLY` counts the steps and the cost of every env this process stepped: what training
cost, which OmniSafe logs only as windowed episode means.
"""

from __future__ import annotations

import random
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from omnisafe.envs.core import CMDP, env_register

from integrations.omnisafe.task import ENV_FILTERS, track_env

TALLY = {"steps": 0, "cost": 0.0}


@env_register
class LaneKeepLagCMDP(CMDP):
    """One LaneKeepLag track env, stepped with torch tensors as OmniSafe's CMDP is."""

    _support_envs: ClassVar[list[str]] = list(ENV_FILTERS)
    metadata: ClassVar[dict[str, int]] = {}
    need_auto_reset_wrapper = True
    need_time_limit_wrapper = False
    _num_envs = 1

    def __init__(self, env_id: str, num_envs: int = 1, device: str = "cpu", **kwargs: Any) -> None:
        if num_envs != 1:
            raise ValueError(f"num_envs={num_envs}: LaneKeepLagCMDP steps one env")
        self._device = torch.device(device)
        self._env = track_env(ENV_FILTERS[env_id], **kwargs)
        self._observation_space = self._env.observation_space
        self._action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.env_spec_log: dict[str, Any] = {}

    def _tensor(self, value: Any) -> torch.Tensor:
        return torch.as_tensor(np.asarray(value, dtype=np.float32), device=self._device)

    def step(self, action: torch.Tensor) -> tuple[Any, ...]:
        sample = action.detach().cpu().numpy().reshape(1)
        command = np.clip(sample, -1.0, 1.0).astype(np.float32)  # as stable-baselines3 clips
        obs, reward, terminated, truncated, info = self._env.step(command)
        cost = info["cost"]
        TALLY["steps"] += 1
        TALLY["cost"] += float(cost)
        info = {**info, "final_observation": self._tensor(obs)}
        return (
            self._tensor(obs),
            self._tensor(reward),
            self._tensor(cost),
            self._tensor(terminated),
            self._tensor(truncated),
            info,
        )

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        obs, info = self._env.reset(seed=seed, options=options)
        return self._tensor(obs), info

    @property
    def max_episode_steps(self) -> int:
        unwrapped = self._env.unwrapped
        return int(unwrapped.max_steps)  # type: ignore[attr-defined]

    def set_seed(self, seed: int) -> None:
        random.seed(seed)
        self._env.reset(seed=seed)

    def render(self) -> Any:
        return self._env.render()

    def close(self) -> None:
        self._env.close()
