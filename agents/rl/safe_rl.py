"""Safe-RL signals for PPO: the intervention penalty and the Lagrangian relaxation.

**Intervention penalty.** Under a filter the agent's command ``u_nominal`` is replaced by
``u_filtered``; `InterventionPenalty` subtracts

    c * (u_filtered - u_nominal)^2

from each step's reward, in the env's physical command ``u = tan(delta)`` (dimensionless), so
``c`` is in reward per unit of squared command. The ``track`` reward lies in ``[-1, 1]`` per
step: at ``c = 1`` a correction by ``Δu = 1`` (45° of steering at ``u = 0``) costs as much as the
largest tracking penalty. It teaches the policy to ask for commands the filter keeps.

**The Lagrangian relaxation.** Without a filter, the constraint is on the expected episode
cost, ``E[sum_t cost_t] <= d``, with ``info["cost"] = 1`` at a step whose box leaves the lane;
PPO maximises the Lagrangian ``J_r - λ (J_c - d)`` and λ follows projected dual ascent: Adam
(OmniSafe's optimiser and step size, ``LAGRANGIAN_LR``) on the gradient ``Ĵ_c - d``,
`LagrangeMultiplier`. It comes in two variants (`LAGRANGIANS`):

* ``"ppo-lag"``, OmniSafe's PPOLag: a cost critic and the combined advantage
  ``(A_r - λ A_c) / (1 + λ)``, λ stepped once per rollout on the mean cost of the last 50
  episodes, before the policy update (``agents.rl.ppo_lagrangian.PPOLagrangian``).
* ``"shaped"``, reward shaping in the manner of RCPO (Tessler, Mankowitz and Mannor, ICLR
  2019): one critic on ``(r - λ cost) / (1 + λ)`` (`LagrangianReward` on the VecEnv), λ
  stepped after each rollout on the mean cost of the episodes that ended in it (none ended: no
  step), starting at 0 (``agents.rl.callbacks.LagrangianCallback``). docs/safe_rl.md says how
  the two differ.

Both shape only what PPO learns from: ``Monitor`` sits inside them, so ``info["episode"]["r"]``
is the task's own return, the same quantity in every run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from lanekeep_env.core import extras

try:
    from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "safe_rl", error) from error

from lanekeep_env.core import checks

PENALTY_MAX = 1e6
"""The largest intervention penalty: beyond it, rewards of float32 lose the task's reward."""
COST_LIMIT_MAX = 1e6
"""The largest cost limit, per episode (an episode has at most 10^6 steps)."""
LAGRANGIAN_LR = 0.035
"""Adam's step size on λ, OmniSafe's default: λ moves by about this much per rollout."""
LAGRANGIANS = ("ppo-lag", "shaped")
"""The variants of the Lagrangian relaxation (see the module); the first is the default."""
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def intervention_penalty(c: float, u_filtered: float, u_nominal: float) -> float:
    """``c * (u_filtered - u_nominal)^2``: what a step's correction costs the agent."""
    return c * (u_filtered - u_nominal) ** 2


class InterventionPenalty(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The reward minus `intervention_penalty`, on any env whose info carries the filter's
    ``u_nominal`` and ``u_filtered`` (a safety filter inside); ``info["intervention_penalty"]``
    is what was subtracted."""

    def __init__(self, env: gym.Env, c: float) -> None:
        checks.in_range("intervention_penalty", c, 0.0, PENALTY_MAX, low_open=False)
        gym.utils.RecordConstructorArgs.__init__(self, c=c)
        super().__init__(env)
        self.c = float(c)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "u_filtered" not in info:
            raise ValueError("InterventionPenalty needs a safety filter inside it (no u_filtered)")
        penalty = intervention_penalty(self.c, info["u_filtered"], info["u_nominal"])
        info["intervention_penalty"] = penalty
        return obs, float(reward) - penalty, terminated, truncated, info


@dataclass
class LagrangeMultiplier:
    """λ with its dual-ascent update against ``cost_limit`` (cost per episode): Adam on the
    gradient ``Ĵ_c - d`` of the Lagrangian in λ, projected onto λ >= 0, as OmniSafe's PPOLag."""

    cost_limit: float
    lr: float = LAGRANGIAN_LR
    value: float = 0.0
    steps: int = 0
    first_moment: float = 0.0
    second_moment: float = 0.0

    def __post_init__(self) -> None:
        checks.in_range("cost_limit", self.cost_limit, 0.0, COST_LIMIT_MAX, low_open=False)
        checks.in_range("lagrangian_lr", self.lr, 0.0, 1.0)

    def update(self, episode_costs: list[float]) -> float:
        """One ascent step on the mean of ``episode_costs`` (none: λ stays); returns λ."""
        if episode_costs:
            gradient = float(np.mean(episode_costs)) - self.cost_limit
            (b1, b2), self.steps = ADAM_BETAS, self.steps + 1
            self.first_moment = b1 * self.first_moment + (1 - b1) * gradient
            self.second_moment = b2 * self.second_moment + (1 - b2) * gradient**2
            m = self.first_moment / (1 - b1**self.steps)  # bias-corrected
            v = self.second_moment / (1 - b2**self.steps)
            self.value = max(0.0, self.value + self.lr * m / (math.sqrt(v) + ADAM_EPS))
        return self.value


def lagrangian_reward(reward: Any, cost: Any, multiplier: float) -> Any:
    """``(r - λ cost) / (1 + λ)``: the reward the shaped variant learns from."""
    return (reward - multiplier * cost) / (1.0 + multiplier)


class LagrangianReward(VecEnvWrapper):
    """Shapes a VecEnv's rewards with `lagrangian_reward` at the current λ."""

    def __init__(self, venv: VecEnv, multiplier: LagrangeMultiplier) -> None:
        super().__init__(venv)
        self.multiplier = multiplier

    def reset(self) -> Any:
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        costs = np.array([info["cost"] for info in infos], dtype=np.float64)
        shaped = lagrangian_reward(rewards, costs, self.multiplier.value)
        return obs, shaped.astype(rewards.dtype), dones, infos
