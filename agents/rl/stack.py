"""The training stack: LaneKeepLag-v0 with the task's defaults, the filter innermost (so that it
sees physical commands and the true state), the task, the action rescaled to ``[-1, 1]`` for the
algorithm, stable-baselines3's ``Monitor`` and the intervention penalty (the ``rl`` extra)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0, also in subprocesses)
from agents.rl.env_wrappers import PicklableRescaleAction, RecordedMonitor
from agents.rl.safe_rl import InterventionPenalty
from agents.rl.tasks import TASK_DEFAULTS, TASKS, TrackTask
from lanekeep_env.core import checks
from lanekeep_env.model.design import FILTER_CHOICES
from wrappers import FILTERS


def make_task_env(
    filter: str = "none", task: str = "center", sampled: bool = True, **env_kwargs: Any
) -> gym.Env:
    """LaneKeepLag-v0 (with the task's defaults) -> filter -> task, in physical commands."""
    checks.choice("task", task, TASKS)
    checks.choice("filter", filter, FILTER_CHOICES)
    env = gym.make("LaneKeepLag-v0", **{**TASK_DEFAULTS[task], **env_kwargs})
    if filter != "none":
        env = FILTERS[filter](env, sampled=sampled)
    return TrackTask(env) if task == "track" else env


def make_env(
    filter: str = "none",
    task: str = "center",
    sampled: bool = True,
    intervention_penalty: float = 0.0,
    **env_kwargs: Any,
) -> gym.Env:
    """The training stack: `make_task_env` -> actions rescaled to [-1, 1] -> Monitor ->
    the intervention penalty where `intervention_penalty > 0` (outside Monitor, so that
    `info["episode"]["r"]` stays the task's return).

    Args:
        filter: `"none"` or a filter's barrier: `"cbf"`, `"lccbf"`, `"bscbf"`, `"hocbf"`.
        task: `"center"` (hold the lane centre) or `"track"` (follow a moving lateral
            reference `y_ref(t)`, m).
        sampled: the filter's `sampled=`: True (default) for the sampled-data filter, False
            for the paper's instantaneous (10)-(11).
        intervention_penalty: `c` of the penalty `c (u_filtered - u_nominal)^2` subtracted
            from each reward (commands dimensionless); 0 for none.
        **env_kwargs: LaneKeepLag-v0's arguments (units as there), over the task's defaults
            (`dt=0.05` s, `init_set="lccbf"`; `track` also `terminate_on_violation=False`).

    Returns:
        The wrapped env, whose actions lie in `[-1, 1]` (`u / u_max`).

    Raises:
        ValueError: an unknown filter or task, an intervention penalty without a filter, or
            an error of the env's or the filter's arguments.
    """
    env = make_task_env(filter, task, sampled, **env_kwargs)
    one = np.ones(1, dtype=np.float32)  # float32 bounds: no precision warning from the Box
    env = RecordedMonitor(PicklableRescaleAction(env, -one, one))
    if intervention_penalty:
        if filter == "none":
            raise ValueError(
                f"intervention_penalty={intervention_penalty!r}: needs a filter (filter='none')"
            )
        env = InterventionPenalty(env, intervention_penalty)
    return env
