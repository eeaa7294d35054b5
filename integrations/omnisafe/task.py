"""The track task as OmniSafe trains on it, without OmniSafe: what `lanekeep_cmdp` steps.

The project's training stack less stable-baselines3's ``Monitor``: LaneKeepLag-v0 with the
task's defaults (`agents.rl.tasks.TASK_DEFAULTS`), the filter, `agents.rl.tasks.TrackTask`, and
actions in ``[-1, 1]`` rescaled to ``u = a u_max``. It imports neither OmniSafe nor
stable-baselines3, so that it runs in either environment, and the tests compare it with
`agents.rl.stack.make_env` step by step.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.rl.tasks import TASK_DEFAULTS, TrackTask
from wrappers import FILTERS

ENV_FILTERS = {"LaneKeepLagTrack-v0": "none", "LaneKeepLagTrackLCCBF-v0": "lccbf"}
"""OmniSafe's env ids for the track task, and the filter each runs under."""
ALGORITHMS = {
    "PPOLag": "lagrange_cfgs",
    "TRPOLag": "lagrange_cfgs",
    "FOCOPS": "lagrange_cfgs",
    "CUP": "lagrange_cfgs",
    "CPO": "algo_cfgs",
    "PCPO": "algo_cfgs",
}
"""OmniSafe's constrained on-policy algorithms that the benchmark runs, and where each takes
its cost limit (a Lagrangian's with its multiplier, a trust region's among its own settings)."""
ROLLOUT = 1024
"""Steps of one OmniSafe epoch in the benchmark: the project's PPO rollout (``n_steps``)."""


def track_env(filter: str = "none", **env_kwargs: Any) -> gym.Env:
    """The track task under ``filter``, its actions in ``[-1, 1]`` (clip them first)."""
    env = gym.make("LaneKeepLag-v0", **{**TASK_DEFAULTS["track"], **env_kwargs})
    if filter != "none":
        env = FILTERS[filter](env)
    return gym.wrappers.RescaleAction(TrackTask(env), -1.0, 1.0)
