"""PPO-Lagrangian as OmniSafe's PPOLag computes it, on stable-baselines3's PPO (the `rl` extra).

Each rollout is one of OmniSafe's epochs; at its end, before PPO's update:

1. **λ**: one projected Adam step (`agents.rl.safe_rl.LagrangeMultiplier`) on
   ``Ĵ_c - d``, where ``Ĵ_c`` is the mean cost of the last ``cost_window`` episodes (50: the
   window of the ``Metrics/EpCost`` statistic that OmniSafe 0.5's PPOLag reads, fixed in
   ``PolicyGradient._init_log``; its ``window_lens: 100`` setting is checked but not used
   there), with no step while no episode has ended, taken *before* the policy update as
   ``PPOLag._update`` takes it. λ starts at OmniSafe's ``lagrangian_multiplier_init``, 0.001.
2. **The cost advantage**: a cost critic ``V_c`` (its own network, the reward critic's layers
   and activation, its own optimiser) and GAE (`gae`) on ``info["cost"]`` with PPO's γ and GAE
   λ, a time-limit truncation bootstrapped with ``γ V_c`` of the last observation as
   stable-baselines3 bootstraps the reward with ``γ V``.
3. **The combined advantage** (`combined_advantage`): the reward advantage standardised over
   the rollout, the cost advantage only centred (OmniSafe's ``OnPolicyBuffer.get``), then
   ``(A_r - λ A_c) / (1 + λ)`` (``PPOLag._compute_adv_surrogate``). PPO's own per-minibatch
   normalisation is off: it would undo the ``1 / (1 + λ)``.

Then PPO's update of the policy and the reward critic on that advantage, and the cost critic's
fit to its GAE targets: ``n_epochs`` passes over the rollout in minibatches of ``batch_size``,
mean squared error plus ``critic_norm_coef`` times the squared weights (OmniSafe's
``use_critic_norm``, 0.001), gradients clipped at PPO's ``max_grad_norm``. Where PPO stops an
update early (``target_kl``), the cost critic still takes its ``n_epochs``.

``info["cost"]`` must be on every step's info (LaneKeepLag-v0 puts it there).
"""

from __future__ import annotations

from collections import deque
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks, extras

try:
    import torch
    from gymnasium import spaces
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.torch_layers import create_mlp
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "PPO-Lagrangian (stable-baselines3 and torch)", error) from error

from agents.rl.safe_rl import LAGRANGIAN_LR, LagrangeMultiplier

LAGRANGIAN_INIT = 0.001
"""λ at the start: OmniSafe's ``lagrangian_multiplier_init``."""
COST_WINDOW = 50
"""Episodes in ``Ĵ_c``: the window of OmniSafe 0.5's ``Metrics/EpCost``, which its λ reads."""
CRITIC_NORM_COEF = 0.001
"""The cost critic's weight penalty: OmniSafe's ``critic_norm_coef``."""
STD_EPS = 1e-8  # OmniSafe's, in the reward advantage's standardisation

DEFAULT_SETTINGS = {
    "cost_window": COST_WINDOW,
    "lagrangian_init": LAGRANGIAN_INIT,
    "critic_norm_coef": CRITIC_NORM_COEF,
}
"""`PPOLagrangian.own_settings` at the defaults: what a run of ``lagrangian="ppo-lag"`` records."""

Array = NDArray[np.float64]


def gae(
    rewards: Array,
    values: Array,
    episode_starts: Array,
    last_values: Array,
    last_dones: Array,
    gamma: float,
    lam: float,
) -> tuple[Array, Array]:
    """Generalised advantage estimates and their value targets over one rollout.

    ``A_t = sum_k (γ λ)^k δ_{t+k}`` within each episode, ``δ_t = r_t + γ V_{t+1} - V_t`` with
    ``V_{t+1} = 0`` past an episode's end; the rollout's last step looks at ``last_values``.

    Args:
        rewards: ``(n_steps, n_envs)``, a truncation's bootstrap already added.
        values: ``V(s_t)``, ``(n_steps, n_envs)``.
        episode_starts: 1 where ``s_t`` starts an episode, ``(n_steps, n_envs)``.
        last_values: ``V`` of the observation after the rollout, ``(n_envs,)``.
        last_dones: 1 where the rollout's last step ended an episode, ``(n_envs,)``.
        gamma: the discount.
        lam: GAE's λ.

    Returns:
        ``(advantages, advantages + values)``, each ``(n_steps, n_envs)``.
    """
    advantages = np.zeros_like(rewards, dtype=np.float64)
    running = np.zeros_like(last_values, dtype=np.float64)
    next_values, next_live = last_values, 1.0 - last_dones
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * next_values * next_live - values[t]
        running = delta + gamma * lam * next_live * running
        advantages[t] = running
        next_values, next_live = values[t], 1.0 - episode_starts[t]
    return advantages, advantages + values


def combined_advantage(reward_advantage: Array, cost_advantage: Array, multiplier: float) -> Array:
    """``(A_r - λ A_c) / (1 + λ)`` with ``A_r`` standardised over the rollout and ``A_c``
    centred, as OmniSafe's PPOLag combines them."""
    a_r = (reward_advantage - reward_advantage.mean()) / (reward_advantage.std() + STD_EPS)
    a_c = cost_advantage - cost_advantage.mean()
    return (a_r - multiplier * a_c) / (1.0 + multiplier)


class PPOLagrangian(PPO):
    """stable-baselines3's PPO with OmniSafe's PPOLag constraint handling (see the module).

    Args:
        policy: as PPO's (an ``ActorCriticPolicy`` on a ``Box`` observation).
        env: as PPO's; every step's info carries ``"cost"``.
        cost_limit: ``d``, the budget of cost per episode.
        lagrangian_lr: Adam's step size on λ (OmniSafe's ``lambda_lr``, 0.035).
        lagrangian_init: λ at the start (OmniSafe's 0.001).
        cost_window: the episodes whose mean cost λ steps on (OmniSafe's 50).
        critic_norm_coef: the cost critic's squared-weight penalty (OmniSafe's 0.001).
        **kwargs: PPO's other arguments; ``normalize_advantage`` must stay False.
    """

    def __init__(
        self,
        policy: Any,
        env: Any,
        cost_limit: float = 25.0,
        lagrangian_lr: float = LAGRANGIAN_LR,
        lagrangian_init: float = LAGRANGIAN_INIT,
        cost_window: int = COST_WINDOW,
        critic_norm_coef: float = CRITIC_NORM_COEF,
        **kwargs: Any,
    ) -> None:
        if kwargs.pop("normalize_advantage", False):
            raise ValueError(
                "normalize_advantage=True: PPO-Lagrangian standardises the reward advantage "
                "over the rollout itself; per minibatch it would undo the 1/(1 + lambda)"
            )
        checks.in_range("lagrangian_init", lagrangian_init, 0.0, 1e6, low_open=False)
        checks.in_range("critic_norm_coef", critic_norm_coef, 0.0, 1e3, low_open=False)
        self.multiplier = LagrangeMultiplier(cost_limit, lagrangian_lr, value=lagrangian_init)
        self.lagrangian_init = float(lagrangian_init)
        self.cost_window = checks.integer("cost_window", cost_window, 1)
        self.critic_norm_coef = float(critic_norm_coef)
        self.episode_costs: deque[float] = deque(maxlen=self.cost_window)
        self.multiplier_curve: list[tuple[int, float]] = []  # (timesteps, λ of the update)
        super().__init__(policy, env, normalize_advantage=False, **kwargs)

    def own_settings(self) -> dict[str, float]:
        """What PPO-Lagrangian adds to PPO's settings, as `run.json` records them."""
        return {
            "cost_window": self.cost_window,
            "lagrangian_init": self.lagrangian_init,
            "critic_norm_coef": self.critic_norm_coef,
        }

    def _setup_model(self) -> None:
        if self.n_steps * self.n_envs < 2:  # PPO checks it only where it normalises
            raise ValueError(
                f"n_steps * n_envs = {self.n_steps * self.n_envs}: PPO-Lagrangian standardises "
                "the reward advantage over the rollout, which needs at least 2 steps"
            )
        super()._setup_model()
        if not isinstance(self.observation_space, spaces.Box):
            raise TypeError(f"PPO-Lagrangian needs a Box observation, not {self.observation_space}")
        arch = self.policy.net_arch
        layers = arch.get("vf", []) if isinstance(arch, dict) else arch  # as PPO's value net
        size = int(np.prod(self.observation_space.shape))
        activation = self.policy.activation_fn
        *hidden, head = create_mlp(size, 1, list(layers), activation)
        hidden_layers = torch.nn.Sequential(*hidden)
        hidden_layers.apply(partial(BasePolicy.init_weights, gain=np.sqrt(2)))
        head.apply(partial(BasePolicy.init_weights, gain=1.0))  # as PPO's value head
        self.cost_critic = torch.nn.Sequential(*hidden_layers, head)
        self.cost_critic.to(self.device)
        self.cost_critic_optimizer = self.policy.optimizer_class(  # type: ignore[call-arg]
            self.cost_critic.parameters(), lr=self.lr_schedule(1), **self.policy.optimizer_kwargs
        )
        self._running_cost = np.zeros(self.n_envs)
        self._step_costs: list[Array] = []
        self._bootstraps: list[tuple[int, int, Any]] = []  # (step, env, last observation)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        return [*state_dicts, "cost_critic", "cost_critic_optimizer"], tensors

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_step_costs", "_bootstraps"]

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: Any = None,
        reset_num_timesteps: bool = True,
        *args: Any,
    ) -> Any:
        fresh = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, *args)
        if fresh:  # the envs were reset: no episode is under way
            self._running_cost = np.zeros(self.n_envs)
        return result

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> bool:
        self._step_costs, self._bootstraps = [], []
        return super().collect_rollouts(*args, **kwargs)

    def _update_info_buffer(self, infos: list[dict[str, Any]], dones: Any = None) -> None:
        """Called by PPO once a step: the step's costs, ended episodes and truncations."""
        super()._update_info_buffer(infos, dones)
        try:
            costs = np.array([float(info["cost"]) for info in infos])
        except KeyError:
            raise KeyError("PPO-Lagrangian needs info['cost'] at every step") from None
        self._running_cost += costs
        ended = np.zeros(len(infos), bool) if dones is None else np.asarray(dones, bool)
        for env in np.flatnonzero(ended):
            self.episode_costs.append(float(self._running_cost[env]))
            self._running_cost[env] = 0.0
            last = infos[env].get("terminal_observation")
            if last is not None and infos[env].get("TimeLimit.truncated", False):
                self._bootstraps.append((len(self._step_costs), int(env), last))
        self._step_costs.append(costs)

    def train(self) -> None:
        """λ's step, the combined advantage, PPO's update, then the cost critic's fit."""
        if self.episode_costs:
            self.multiplier.update(list(self.episode_costs))
            self.logger.record("safety/window_episode_cost", float(np.mean(self.episode_costs)))
        value = self.multiplier.value
        self.multiplier_curve.append((self.num_timesteps, value))
        self.logger.record("safety/lagrange_multiplier", value)
        observations, cost_returns = self.prepare_advantages(value)
        super().train()
        self.fit_cost_critic(observations, cost_returns)

    def cost_values(self, observations: Any) -> Array:
        """``V_c`` of a batch of observations, without gradients."""
        batch = torch.as_tensor(np.asarray(observations), dtype=torch.float32, device=self.device)
        with torch.no_grad():
            return self.cost_critic(batch.reshape(len(batch), -1)).cpu().numpy()[:, 0]

    def prepare_advantages(self, multiplier: float) -> tuple[Array, Array]:
        """Puts the combined advantage in the rollout buffer; returns the rollout's observations
        and the cost critic's targets, flattened."""
        buffer = self.rollout_buffer
        n_steps, n_envs = buffer.rewards.shape
        costs = np.array(self._step_costs, dtype=np.float64)
        if costs.shape != (n_steps, n_envs):
            raise RuntimeError(f"{costs.shape} costs recorded for a {n_steps}x{n_envs} rollout")
        if self._bootstraps:  # the truncated episodes' last observations, in one batch
            steps, envs, lasts = zip(*self._bootstraps, strict=True)
            costs[list(steps), list(envs)] += self.gamma * self.cost_values(np.stack(lasts))
        observations = buffer.observations.reshape(n_steps * n_envs, -1)
        values = self.cost_values(observations).reshape(n_steps, n_envs)
        assert self._last_obs is not None and self._last_episode_starts is not None
        cost_advantage, cost_returns = gae(
            costs,
            values,
            buffer.episode_starts,
            self.cost_values(self._last_obs),
            self._last_episode_starts.astype(np.float64),
            self.gamma,
            self.gae_lambda,
        )
        combined = combined_advantage(buffer.advantages, cost_advantage, multiplier)
        buffer.advantages[:] = combined.astype(buffer.advantages.dtype)
        return observations.copy(), cost_returns.reshape(-1)

    def fit_cost_critic(self, observations: Array, targets: Array) -> None:
        """``n_epochs`` passes of minibatch regression of ``V_c`` on its GAE targets."""
        self._update_learning_rate(self.cost_critic_optimizer)
        obs = torch.as_tensor(observations, dtype=torch.float32, device=self.device)
        target = torch.as_tensor(targets, dtype=torch.float32, device=self.device)
        losses = []
        for _ in range(self.n_epochs):
            for index in torch.randperm(len(obs), device=self.device).split(self.batch_size):
                predicted = self.cost_critic(obs[index])[:, 0]
                weights = sum((p**2).sum() for p in self.cost_critic.parameters())
                loss = torch.nn.functional.mse_loss(predicted, target[index])
                loss = loss + self.critic_norm_coef * weights
                self.cost_critic_optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.cost_critic.parameters(), self.max_grad_norm)
                self.cost_critic_optimizer.step()
                losses.append(loss.item())
        self.logger.record("train/cost_value_loss", float(np.mean(losses)))
