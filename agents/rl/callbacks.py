"""stable-baselines3 callbacks for training under a filter or a cost constraint.

* `SafetyCallback` counts violations, interventions and episode costs, and logs them
  (``safety/*``) with the learning curve. It works with every algorithm: an off-policy one
  (SAC, TD3) ends a "rollout" every few steps, so its window spans at least ``window`` steps.
* `LagrangianCallback` takes a dual-ascent step on λ after each rollout
  (`agents.rl.safe_rl`).
* `ProgressCallback` calls a function every so many steps: a run's snapshot for a scheduler
  (Ray Tune's ASHA).
* `CorrectedActionCallback` makes PPO learn from the command the filter sent: where the
  filter changed the command, it stores that command as the action taken, with its
  log-probability under the policy that collected the rollout.

`LagrangianCallback` and `CorrectedActionCallback` read what PPO's rollouts are (one dual step
per rollout; the rollout buffer): `agents.rl.algorithms.check_safety_options` keeps them to
PPO. The others read only the infos of each step, which every algorithm hands its callbacks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from lanekeep_env.core import extras

try:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "callbacks", error) from error

from agents.rl.safe_rl import LagrangeMultiplier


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


def ended_episodes(infos: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Monitor's ``info["episode"]`` of each episode that ended at this step."""
    return [info["episode"] for info in infos if "episode" in info]


class SafetyCallback(BaseCallback):
    """Logs ``safety/*`` during training; keeps the learning and violation curves.

    ``safety/violations_total`` and ``safety/violation_episodes_total`` count from the start of
    training; ``safety/episode_cost`` and ``safety/filter_active_rate`` are of the last window:
    the rollouts since the last point of the violations curve, at least ``window`` steps (0:
    every rollout, which is PPO's 1024 steps; SAC's and TD3's rollouts are a step or a few, and
    a point a step would make the curve as long as the run).

    Args:
        window: the fewest steps between two points of the violations curve (and two logs).
    """

    def __init__(self, window: int = 0) -> None:
        super().__init__()
        self.window = window
        self.counter = SafetyCounter()
        self.curve: list[tuple[int, float]] = []  # (timesteps, episode return)
        self.cost_curve: list[tuple[int, float]] = []  # (timesteps, episode cost)
        self.violations_curve: list[tuple[int, int]] = []  # (timesteps, violating steps so far)
        self._window_active = self._window_steps = 0
        self._window_costs: list[float] = []

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        self.counter.update(infos, dones)
        self._window_steps += len(infos)
        self._window_active += sum(bool(i.get("filter_active", False)) for i in infos)
        for episode in ended_episodes(infos):
            self.curve.append((self.num_timesteps, episode["r"]))
            self.cost_curve.append((self.num_timesteps, episode["cost"]))
            self._window_costs.append(episode["cost"])
        return True

    def _on_rollout_end(self) -> None:
        if self._window_steps >= max(1, self.window):
            self.close_window()

    def _on_training_end(self) -> None:
        if self._window_steps:  # an off-policy run ends inside a window: its last point
            self.close_window()

    def close_window(self) -> None:
        """A point of the violations curve, and the window's logs; a new window."""
        s = self.counter.summary()
        self.violations_curve.append((self.num_timesteps, int(s["violation_steps"])))
        self.logger.record("safety/violations_total", s["violation_steps"])
        self.logger.record("safety/violation_episodes_total", s["violation_episodes"])
        self.logger.record("safety/singular_total", s["singular_steps"])
        self.logger.record(
            "safety/filter_active_rate", self._window_active / max(1, self._window_steps)
        )
        if self._window_costs:
            self.logger.record("safety/episode_cost", float(np.mean(self._window_costs)))
        self._window_active = self._window_steps = 0
        self._window_costs = []


class LagrangianCallback(BaseCallback):
    """PPO-Lagrangian's dual ascent: after each rollout, λ steps on its episodes' mean cost."""

    def __init__(self, multiplier: LagrangeMultiplier) -> None:
        super().__init__()
        self.multiplier = multiplier
        self.costs: list[float] = []
        self.curve: list[tuple[int, float]] = []  # (timesteps, λ after the rollout)

    def _on_rollout_start(self) -> None:
        self.costs = []

    def _on_step(self) -> bool:
        self.costs += [episode["cost"] for episode in ended_episodes(self.locals["infos"])]
        return True

    def _on_rollout_end(self) -> None:
        value = self.multiplier.update(self.costs)
        self.curve.append((self.num_timesteps, value))
        self.logger.record("safety/lagrange_multiplier", value)


class CorrectedActionCallback(BaseCallback):
    """Stores the filtered command as the action taken, where the filter changed it.

    The rollout's transitions are those of the command that was sent, so PPO's data are
    consistent with it; the stored log-probabilities are recomputed for the stored actions under
    the policy that collected them (no update has happened yet at the end of the rollout), so
    PPO's first ratio is 1 as usual. Actions are in PPO's ``[-1, 1]`` units: ``u / u_max``.
    """

    def __init__(self, u_max: float) -> None:
        super().__init__()
        self.u_max = u_max
        self.rows: list[list[float]] = []
        self.active: list[list[bool]] = []

    def _init_callback(self) -> None:
        if not isinstance(self.model, OnPolicyAlgorithm):
            raise TypeError(f"{type(self).__name__} needs an on-policy algorithm such as PPO")

    def _on_rollout_start(self) -> None:
        self.rows, self.active = [], []

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        self.rows.append([info["u_filtered"] / self.u_max for info in infos])
        self.active.append([bool(info["filter_active"]) for info in infos])
        return True

    def _on_rollout_end(self) -> None:
        assert isinstance(self.model, OnPolicyAlgorithm)  # checked at the start
        buffer = self.model.rollout_buffer
        active = np.array(self.active)
        buffer.actions[active, 0] = np.array(self.rows, dtype=np.float32)[active]
        n_steps, n_envs = active.shape
        device = self.model.device
        obs = torch.as_tensor(buffer.observations.reshape(n_steps * n_envs, -1), device=device)
        actions = torch.as_tensor(buffer.actions.reshape(n_steps * n_envs, -1), device=device)
        with torch.no_grad():
            _, log_prob, _ = self.model.policy.evaluate_actions(obs, actions)
        buffer.log_probs[:] = log_prob.cpu().numpy().reshape(n_steps, n_envs)


class ProgressCallback(BaseCallback):
    """Calls ``on_progress()`` every ``every`` steps, from the first step at which an episode
    has ended on (a scheduler such as Tune's ASHA judges a run by its episodes' returns).

    Args:
        on_progress: called without arguments.
        every: the fewest steps between two calls.
    """

    def __init__(self, on_progress: Callable[[], None], every: int) -> None:
        super().__init__()
        self.on_progress, self.every = on_progress, every
        self.episodes = 0
        self._next = every

    def _on_step(self) -> bool:
        self.episodes += len(ended_episodes(self.locals["infos"]))
        if self.num_timesteps >= self._next and self.episodes:
            self._next = self.num_timesteps + self.every
            self.on_progress()
        return True
