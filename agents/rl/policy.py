"""A trained policy loaded with what it was trained on (the ``rl`` extra)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.rl import algorithms
from agents.rl.stack import make_task_env
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, DT_RANGE

try:
    from stable_baselines3.common.base_class import BaseAlgorithm
except ImportError as error:  # the `rl` extra is not installed
    from lanekeep_env.core import extras

    raise extras.missing("rl", "loading a policy (stable-baselines3)", error) from error


class TrainedPolicy:
    """A saved model (PPO, SAC or TD3) with what it was trained on.

    `predict` is stable-baselines3's, except that it returns the physical command
    `u = tan(delta)` that LaneKeepLag-v0 takes, undoing the `[-1, 1]` rescaling of training.
    [make_env][agents.rl.policy.TrainedPolicy.make_env] rebuilds the env it was trained on, for
    that `predict`. [load][agents.rl.policy.load] builds one.

    Args:
        model: the stable-baselines3 model.
        run: the run's record, `run.json` as a dict (its `task`, `filter` and `env_kwargs`).
    """

    def __init__(self, model: BaseAlgorithm, run: dict[str, Any]) -> None:
        self.model, self.run = model, run
        self.task, self.filter = run["task"], run["filter"]
        self.u_max = math.tan(run["env_kwargs"].get("delta_max", DEFAULT_DELTA_MAX))

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The policy's physical command for each observation.

        Args:
            observation: one observation of the env it was trained on, or a batch.
            state: the recurrent state, as stable-baselines3's `predict` takes it.
            episode_start: whether each observation starts an episode, as there.
            deterministic: the policy's mean action (default) rather than a sample.

        Returns:
            `(action, state)`: float32 commands `u = tan(delta_cmd)`, dimensionless, in
                `[-u_max, u_max]` for the model's actions in `[-1, 1]`; and the next state.
        """
        action, state = self.model.predict(observation, state, episode_start, deterministic)
        return (action * self.u_max).astype(np.float32), state

    def make_env(self, filter: str | None = None, **env_kwargs: Any) -> gym.Env:
        """The env the model was trained on (LaneKeepLag-v0 with its parameters -> its filter ->
        its task), taking the physical commands of `predict`. `filter` deploys it
        under another filter (`"none"`: without one); `env_kwargs` override the car's.

        Args:
            filter: the filter to deploy under; None: the one it was trained under.
            **env_kwargs: LaneKeepLag-v0's arguments (units as there) over those of training.

        Returns:
            The env, unscaled: its actions are physical commands `u`.
        """
        return make_task_env(
            self.filter if filter is None else filter,
            self.task,
            **{**self.run["env_kwargs"], **env_kwargs},
        )


def load(path: str | Path) -> TrainedPolicy:
    """The policy in `path`: a model file saved by [train][agents.rl.ppo.train] (with the
    `run.json` that it writes beside it), or the folder that holds `model.zip` and `run.json`.
    The model is loaded with the class of the algorithm that `run.json` names (PPO for a
    record without one: those were written before there was a choice; PPO-Lagrangian's
    `PPOLagrangian` where it records ``"lagrangian": "ppo-lag"``).

    Args:
        path: the model file, or its folder.

    Returns:
        The policy, with what it was trained on.

    Raises:
        TypeError: `path` is not a path.
        FileNotFoundError: no model file there, or no `run.json` beside it.
        ValueError: the file is not a stable-baselines3 model of the recorded algorithm, or
            `run.json` is not a run record of `train`.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path={path!r}: must be a path to a model file or its folder")
    path = Path(path)
    model_file = path / "model.zip" if path.is_dir() else path
    if not model_file.is_file():
        raise FileNotFoundError(f"{model_file}: no such model file")
    run_file = model_file.with_name("run.json")
    if not run_file.is_file():
        raise FileNotFoundError(
            f"{run_file}: missing; a model needs the run.json that agents.train writes beside it"
        )
    try:
        run = json.loads(run_file.read_text())
        algorithm = algorithms.recorded_algorithm(run)[0]
        cls = algorithms.model_class(algorithm, algorithms.recorded_lagrangian(run))
    except (ValueError, TypeError, AttributeError) as error:
        raise ValueError(f"{run_file}: not a run record of agents.train ({error!r})") from error
    try:
        model = cls.load(model_file, device="cpu")
    except Exception as error:  # stable-baselines3 raises many kinds for a file that is not one
        name = cls.__name__
        raise ValueError(f"{model_file}: not a stable-baselines3 {name} model ({error})") from error
    try:
        checks.in_range("dt", run["env_kwargs"]["dt"], *DT_RANGE, "s", low_open=False)
        return TrainedPolicy(model, run)
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{run_file}: not a run record of agents.train ({error!r})") from error
