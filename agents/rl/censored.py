"""Learning from the corrected action, soundly: PPO on the probability of the command sent.

Under a filter whose admissible commands at a state form an interval ``[lo, hi]`` (every
sampled filter here: its condition is a concave quadratic in ``u``,
`lanekeep_env.model.safety.nearest_feasible`), the command sent is the policy's sample clipped
into it. Where the filter cut a sample from above, the car executed ``hi``, and every sample
``a >= hi`` (in PPO's units, ``u / u_max``) would have made it execute ``hi``: the probability
of what was executed is the Gaussian's tail ``P(a >= hi) = Φ((μ - hi) / σ)``, not its density
at ``hi``. Cut from below, ``P(a <= lo)``. Where the filter is singular it sends the same
command whatever the sample, with probability 1. stable-baselines3's own clip of the sample to
``[-1, 1]`` is a cut like the filter's, at ``±1``: a sample beyond it executed ``±u_max``, with
the probability of the tail. Elsewhere the sample itself is what acted.

`CensoredActionCallback` stores, at the end of each rollout, the command sent where the filter
acted, with a side (``CUT_FROM_ABOVE``, ``CUT_FROM_BELOW``, ``SINGULAR``; ``SAMPLED``
elsewhere) in `CensoredRolloutBuffer`; `CensoredPolicy` then takes the log-probability of
each stored action as `censored_log_prob` gives it, in PPO's ratio and its recomputed old
log-probabilities alike. The likelihood of the executed command is a coarsening of the
sample's that keeps everything the env reacts to, so its score is an unbiased policy gradient
where the reward too depends on the executed command alone: the clipped-action policy
gradient (Fujita and Maeda, "Clipped Action Policy Gradient", ICML 2018), with the filter's
interval as the clip. The intervention penalty depends on the sample itself, so the two are
not combined (`agents.rl.algorithms.check_safety_options` refuses it). The sampled filters
clip into an interval that depends on the state alone; the continuous-time HOCBF at
``lg = 0`` sends the sample when it is singular, which this likelihood would miss, and the
training stack always uses the sampled filters. Relabelling with the density instead
(`agents.rl.callbacks.CorrectedActionCallback`) has no such property; docs/safe_rl.md says
where its gradient has the wrong sign.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lanekeep_env.core import extras

try:
    import torch
    from stable_baselines3.common.buffers import RolloutBuffer
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.type_aliases import RolloutBufferSamples
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "censored corrected actions", error) from error

SAMPLED, CUT_FROM_ABOVE, CUT_FROM_BELOW, SINGULAR = 0.0, 1.0, -1.0, 2.0
"""What a stored action is: the sample, the upper or the lower end of the filter's interval,
or the command of a singular filter (independent of the sample)."""


def censored_log_prob(
    mean: torch.Tensor, std: torch.Tensor, taken: torch.Tensor, side: torch.Tensor
) -> torch.Tensor:
    """The log-probability of what was executed under ``N(mean, std^2)`` (one action
    dimension, shapes ``(batch,)``): the density at a sample, the log tail beyond a bound the
    filter cut at, 0 where the filter was singular."""
    z = (mean - taken) / std
    density = torch.distributions.Normal(mean, std).log_prob(taken)
    out = torch.where(side == CUT_FROM_ABOVE, torch.special.log_ndtr(z), density)
    out = torch.where(side == CUT_FROM_BELOW, torch.special.log_ndtr(-z), out)
    return torch.where(side == SINGULAR, torch.zeros_like(out), out)


class CensoredRolloutBuffer(RolloutBuffer):
    """PPO's rollout buffer with each action's side (`censored_log_prob`), handed to the
    policy as a second action column."""

    def reset(self) -> None:
        super().reset()
        self.sides = np.full((self.buffer_size, self.n_envs), SAMPLED, dtype=np.float32)

    def get(self, batch_size: int | None = None) -> Any:
        if not self.generator_ready:  # flattened as the other arrays are, once
            self._flat_sides = self.swap_and_flatten(self.sides)
        yield from super().get(batch_size)

    def _get_samples(self, batch_inds: np.ndarray, env: Any = None) -> RolloutBufferSamples:
        samples = super()._get_samples(batch_inds, env)
        sides = self.to_torch(self._flat_sides[batch_inds])
        return samples._replace(actions=torch.cat([samples.actions, sides], dim=1))


class CensoredPolicy(ActorCriticPolicy):
    """An actor-critic whose `evaluate_actions` reads ``(action, side)`` pairs with
    `censored_log_prob`; a plain action is a sample, as in PPO. One action dimension only
    (a second column would read as a side)."""

    def __init__(self, observation_space: Any, action_space: Any, *args: Any, **kwargs: Any):
        if getattr(action_space, "shape", None) != (1,):
            raise ValueError(f"CensoredPolicy takes one action dimension, not {action_space}")
        super().__init__(observation_space, action_space, *args, **kwargs)

    def evaluate_actions(self, obs: Any, actions: torch.Tensor) -> Any:
        if actions.shape[-1] == 1:
            return super().evaluate_actions(obs, actions)
        features = self.extract_features(obs)
        latent_pi, latent_vf = self.mlp_extractor(features)
        distribution = self._get_action_dist_from_latent(latent_pi).distribution
        assert isinstance(distribution, torch.distributions.Normal)  # a Box action's Gaussian
        mean, std = distribution.mean[:, 0], distribution.stddev[:, 0]
        log_prob = censored_log_prob(mean, std, actions[:, 0], actions[:, 1])
        entropy = distribution.entropy().sum(dim=1)
        return self.value_net(latent_vf), log_prob, entropy


class CensoredActionCallback(BaseCallback):
    """Stores the command the filter sent, with its side, where the filter acted; then every
    action's log-probability under the policy that collected the rollout (no update has
    happened yet, so PPO's first ratio is 1). Needs PPO built with `CensoredPolicy` and
    `CensoredRolloutBuffer`."""

    def __init__(self, u_max: float) -> None:
        super().__init__()
        self.u_max = u_max
        self.rows: list[list[tuple[float, float]]] = []

    def _init_callback(self) -> None:
        model = self.model
        if not isinstance(model, OnPolicyAlgorithm) or not isinstance(
            model.rollout_buffer, CensoredRolloutBuffer
        ):
            raise TypeError(f"{type(self).__name__} needs PPO with a CensoredRolloutBuffer")

    def _on_rollout_start(self) -> None:
        self.rows = []

    def _on_step(self) -> bool:
        self.rows.append([side_of(info, self.u_max) for info in self.locals["infos"]])
        return True

    def _on_rollout_end(self) -> None:
        assert isinstance(self.model, OnPolicyAlgorithm)  # checked at the start
        buffer = self.model.rollout_buffer
        assert isinstance(buffer, CensoredRolloutBuffer)
        rows = np.array(self.rows, dtype=np.float32)  # (n_steps, n_envs, 2)
        sampled = buffer.actions[..., 0]
        saturated = (rows[..., 1] == SAMPLED) & (np.abs(sampled) >= 1.0)  # stable-baselines3's clip
        rows[saturated, 0] = np.sign(sampled[saturated])
        rows[saturated, 1] = np.where(sampled[saturated] > 0, CUT_FROM_ABOVE, CUT_FROM_BELOW)
        acted = rows[..., 1] != SAMPLED
        buffer.actions[acted, 0] = rows[..., 0][acted]
        buffer.sides[:] = rows[..., 1]
        n = buffer.buffer_size * buffer.n_envs
        device = self.model.device
        obs = torch.as_tensor(buffer.observations.reshape(n, -1), device=device)
        pairs = np.stack([buffer.actions.reshape(n), buffer.sides.reshape(n)], axis=1)
        with torch.no_grad():
            _, log_prob, _ = self.model.policy.evaluate_actions(obs, torch.as_tensor(pairs))
        buffer.log_probs[:] = log_prob.cpu().numpy().reshape(buffer.log_probs.shape)


def side_of(info: dict[str, Any], u_max: float) -> tuple[float, float]:
    """``(command sent in PPO's units, side)`` of one step's filter info."""
    sent = info["u_filtered"] / u_max
    if info["singular"]:
        return sent, SINGULAR
    if not info["filter_active"]:
        return sent, SAMPLED
    return sent, CUT_FROM_ABOVE if info["u_nominal"] > info["u_filtered"] else CUT_FROM_BELOW
