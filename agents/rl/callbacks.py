"""stable-baselines3 callbacks for training under a filter or a cost constraint.

* `SafetyCallback` counts violations, interventions and episode costs, and logs them
  (``safety/*``) with the learning curve.
* `LagrangianCallback` takes a dual-ascent step on λ after each rollout
  (`agents.rl.safe_rl`).
* `CorrectedActionCallback` makes PPO learn from the command the filter sent: where the
  filter changed the command, it stores that command as the action taken, with its
  log-probability under the policy that collected the rollout.
"""

from __future__ import annotations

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
    training; ``safety/episode_cost`` and ``safety/filter_active_rate`` are of the last rollout.
    """

    def __init__(self) -> None:
        super().__init__()
        self.counter = SafetyCounter()
        self.curve: list[tuple[int, float]] = []  # (timesteps, episode return)
        self.cost_curve: list[tuple[int, float]] = []  # (timesteps, episode cost)
        self.violations_curve: list[tuple[int, int]] = []  # (timesteps, violating steps so far)
        self._rollout_active = self._rollout_steps = 0
        self._rollout_costs: list[float] = []

    def _on_rollout_start(self) -> None:
        self._rollout_active = self._rollout_steps = 0
        self._rollout_costs = []

    def _on_step(self) -> bool:
        infos, dones = self.locals["infos"], self.locals["dones"]
        self.counter.update(infos, dones)
        self._rollout_steps += len(infos)
        self._rollout_active += sum(bool(i.get("filter_active", False)) for i in infos)
        for episode in ended_episodes(infos):
            self.curve.append((self.num_timesteps, episode["r"]))
            self.cost_curve.append((self.num_timesteps, episode["cost"]))
            self._rollout_costs.append(episode["cost"])
        return True

    def _on_rollout_end(self) -> None:
        s = self.counter.summary()
        self.violations_curve.append((self.num_timesteps, int(s["violation_steps"])))
        self.logger.record("safety/violations_total", s["violation_steps"])
        self.logger.record("safety/violation_episodes_total", s["violation_episodes"])
        self.logger.record("safety/singular_total", s["singular_steps"])
        self.logger.record(
            "safety/filter_active_rate", self._rollout_active / max(1, self._rollout_steps)
        )
        if self._rollout_costs:
            self.logger.record("safety/episode_cost", float(np.mean(self._rollout_costs)))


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
