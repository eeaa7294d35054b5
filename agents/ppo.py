"""PPO nominal policies trained under a safety filter (stable-baselines3; the ``rl`` extra).

:func:`make_env` stacks the env for training: the filter innermost on LaneKeepLag-v0, so that it
sees physical commands and the true state; then the task; then the action rescaled to ``[-1, 1]``
for PPO; then stable-baselines3's ``Monitor``. :func:`train` trains and saves ``model.zip`` with
``run.json`` (env, filter and task parameters, seed, safety counts, learning curve);
:func:`load` returns a policy with ``predict`` that ``scripts/evaluate.py`` accepts.

Task defaults: ``dt = 0.05`` s (200 steps per 10 s episode, an RL-friendly horizon; the sampled
filters keep their guarantee up to 0.1 s) and initial states from S_lc ∩ S~, so that training
under LCCBF is safe from its first step.
"""

from __future__ import annotations

import json
import math
import os
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
except ImportError as error:  # the `rl` extra is not installed
    raise ImportError(
        f"PPO needs stable-baselines3 and torch ({error.name} is missing): "
        "pip install 'lanekeep-lag[rl]'"
    ) from error

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0, also in subprocesses)
from agents.tasks import TASKS, TrackTask
from lanekeep_env import checks
from lanekeep_env.env import DEFAULT_DELTA_MAX, DT_RANGE
from wrappers import FILTERS

TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "center": {"dt": 0.05, "init_set": "lccbf"},
    "track": {"dt": 0.05, "init_set": "lccbf", "terminate_on_violation": False},
}
PPO_SETTINGS: dict[str, Any] = {
    "n_steps": 1024,
    "batch_size": 128,
    "policy_kwargs": {"net_arch": [64, 64]},
}


def make_task_env(
    filter: str = "none", task: str = "center", sampled: bool = True, **env_kwargs: Any
) -> gym.Env:
    """LaneKeepLag-v0 (with the task's defaults) -> filter -> task, in physical commands."""
    checks.choice("task", task, TASKS)
    checks.choice("filter", filter, ("none", *FILTERS))
    env = gym.make("LaneKeepLag-v0", **{**TASK_DEFAULTS[task], **env_kwargs})
    if filter != "none":
        env = FILTERS[filter](env, sampled=sampled)
    return TrackTask(env) if task == "track" else env


def make_env(
    filter: str = "none", task: str = "center", sampled: bool = True, **env_kwargs: Any
) -> gym.Env:
    """The training stack: :func:`make_task_env` -> actions rescaled to [-1, 1] -> Monitor."""
    env = make_task_env(filter, task, sampled, **env_kwargs)
    one = np.ones(1, dtype=np.float32)  # float32 bounds: no precision warning from the Box
    return RecordedMonitor(gym.wrappers.RescaleAction(env, -one, one))


class RecordedMonitor(Monitor, gym.utils.RecordConstructorArgs):
    """stable-baselines3's ``Monitor``, recording its arguments as gymnasium's own wrappers do,
    so that the env spec of the whole stack can rebuild it (``gymnasium``'s ``check_env`` does)."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **kwargs)
        Monitor.__init__(self, env, **kwargs)


class SafetyCounter:
    """Counts, over the steps of a run, lane violations, filter interventions and singularities."""

    def __init__(self) -> None:
        self.steps = self.violation_steps = self.violation_episodes = 0
        self.active_steps = self.singular_steps = self.episodes = 0
        self._violated: dict[int, bool] = {}

    def update(self, infos: list[dict[str, Any]], dones: Any) -> None:
        for i, (info, done) in enumerate(zip(infos, dones, strict=True)):
            self.steps += 1
            self.violation_steps += bool(info["violation"])
            self.active_steps += bool(info.get("filter_active", False))
            self.singular_steps += bool(info.get("singular", False))
            self._violated[i] = self._violated.get(i, False) or bool(info["violation"])
            if done:
                self.episodes += 1
                self.violation_episodes += self._violated.pop(i)

    def summary(self) -> dict[str, float]:
        return {
            "steps": self.steps,
            "violation_steps": self.violation_steps,
            "violation_episodes": self.violation_episodes,
            "episodes": self.episodes,
            "filter_active_rate": self.active_steps / max(1, self.steps),
            "singular_steps": self.singular_steps,
        }


class SafetyCallback(BaseCallback):
    """Logs ``safety/*`` counts during training, and the learning curve from Monitor."""

    def __init__(self) -> None:
        super().__init__()
        self.counter = SafetyCounter()
        self.curve: list[tuple[int, float]] = []  # (timesteps, episode return)
        self.violations_curve: list[tuple[int, int]] = []  # (timesteps, cumulative violation steps)

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        self.counter.update(infos, dones)
        self.curve += [
            (self.num_timesteps, info["episode"]["r"]) for info in infos if "episode" in info
        ]
        return True

    def _on_rollout_end(self) -> None:
        s = self.counter.summary()
        self.violations_curve.append((self.num_timesteps, int(s["violation_steps"])))
        self.logger.record("safety/violations", s["violation_steps"])
        self.logger.record("safety/violation_episodes", s["violation_episodes"])
        self.logger.record("safety/filter_active_rate", s["filter_active_rate"])
        self.logger.record("safety/singular", s["singular_steps"])


def train(
    out: Path,
    filter: str = "none",
    task: str = "center",
    timesteps: int = 100_000,
    seed: int = 0,
    n_envs: int = 1,
    subproc: bool = False,
    tensorboard: str | None = None,
    progress_bar: bool = False,
    **env_kwargs: Any,
) -> PPO:
    """Train PPO on the task under the filter, save ``out/model.zip`` and ``out/run.json``."""
    import torch

    if tensorboard is not None:
        require_tensorboard()
    torch.set_num_threads(1)
    factory = partial(make_env, filter=filter, task=task, **env_kwargs)
    venv = (SubprocVecEnv if subproc and n_envs > 1 else DummyVecEnv)([factory] * n_envs)
    venv.seed(seed)
    model = PPO(
        "MlpPolicy", venv, seed=seed, tensorboard_log=tensorboard, verbose=0, **PPO_SETTINGS
    )
    callback = SafetyCallback()
    model.learn(total_timesteps=timesteps, callback=callback, progress_bar=progress_bar)
    venv.close()
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    run = {
        "filter": filter, "task": task, "seed": seed, "timesteps": timesteps, "n_envs": n_envs,
        "env_kwargs": {**TASK_DEFAULTS[task], **env_kwargs}, "ppo": PPO_SETTINGS,
        "safety": callback.counter.summary(), "learning_curve": callback.curve,
        "violations_curve": callback.violations_curve,
    }  # fmt: skip
    (out / "run.json").write_text(json.dumps(run, indent=1, default=float))
    return model


def require_tensorboard() -> None:
    """An ImportError naming the extra, unless tensorboard (for ``--tensorboard``) is there."""
    try:
        import tensorboard  # noqa: F401
    except ImportError as error:
        message = "--tensorboard needs tensorboard: pip install 'lanekeep-lag[rl]'"
        raise ImportError(message) from error


class TrainedPolicy:
    """A saved PPO model with what it was trained on.

    ``predict`` is stable-baselines3's, except that it returns the physical command
    ``u = tan(delta)`` that LaneKeepLag-v0 takes, undoing the ``[-1, 1]`` rescaling of training.
    :meth:`make_env` rebuilds the env it was trained on, for that ``predict``.
    """

    def __init__(self, model: PPO, run: dict[str, Any]) -> None:
        self.model, self.run = model, run
        self.task, self.filter = run["task"], run["filter"]
        self.u_max = math.tan(run["env_kwargs"].get("delta_max", DEFAULT_DELTA_MAX))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:  # fmt: skip
        action, state = self.model.predict(observation, state, episode_start, deterministic)
        return (action * self.u_max).astype(np.float32), state

    def make_env(self, filter: str | None = None, **env_kwargs: Any) -> gym.Env:
        """The env the model was trained on (LaneKeepLag-v0 with its parameters -> its filter ->
        its task), taking the physical commands of :meth:`predict`. ``filter`` deploys it
        under another filter (``"none"``: without one); ``env_kwargs`` override the car's."""
        return make_task_env(
            self.filter if filter is None else filter, self.task,
            **{**self.run["env_kwargs"], **env_kwargs},
        )  # fmt: skip


def load(path: str | Path) -> TrainedPolicy:
    """The policy in ``path``: a model file saved by :func:`train` (with the ``run.json`` that
    :func:`train` writes beside it), or the folder that holds ``model.zip`` and ``run.json``."""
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
        model = PPO.load(model_file, device="cpu")
    except Exception as error:  # stable-baselines3 raises many kinds for a file that is not one
        raise ValueError(f"{model_file}: not a stable-baselines3 PPO model ({error})") from error
    try:
        run = json.loads(run_file.read_text())
        checks.in_range("dt", run["env_kwargs"]["dt"], *DT_RANGE, "s", low_open=False)
        return TrainedPolicy(model, run)
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{run_file}: not a run record of agents.train ({error!r})") from error
