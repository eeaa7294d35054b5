"""The safe-RL step API: the cost as its own element of the step tuple, and back.

Safety-Gymnasium's environments return ``(obs, reward, cost, terminated, truncated, info)``;
Gymnasium's return five elements, and LaneKeepLag's put the cost in ``info["cost"]`` (1 at a
step whose box leaves the lane). `CostInTuple` turns a Gymnasium env whose info carries a cost
into a Safety-Gymnasium one, for safe-RL code written against that API (OmniSafe's, for
instance); `CostInInfo` turns a Safety-Gymnasium env back into a Gymnasium one, the cost in
``info["cost"]``, so that Gymnasium's wrappers and stable-baselines3 take it. They behave as
Safety-Gymnasium's own conversions (``Gymnasium2SafetyGymnasium`` and
``SafetyGymnasium2Gymnasium`` in ``safety_gymnasium.wrappers``) are documented to: a missing
cost is an error naming it, and a cost already in the info is overwritten with a warning.

    env = CostInTuple(gym.make("LaneKeepLag-v0", terminate_on_violation=False))
    obs, reward, cost, terminated, truncated, info = env.step(env.action_space.sample())

Choices where Safety-Gymnasium's conversions are silent: the cost is passed on as the env
gives it (a float here), ``reset`` is unchanged (its info carries no cost), and a vector env is
not taken (a `gymnasium.vector.VectorEnv` has its own wrapper base).
"""

from __future__ import annotations

import warnings
from typing import Any, SupportsFloat

import gymnasium as gym

SafeStep = tuple[Any, SupportsFloat, Any, bool, bool, dict[str, Any]]
"""``(obs, reward, cost, terminated, truncated, info)``."""


class CostInTuple(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A Gymnasium env whose ``info["cost"]`` is the cost, as a Safety-Gymnasium env: ``step``
    returns ``(obs, reward, cost, terminated, truncated, info)`` (the info keeps the cost too).

    Raises:
        ValueError: at a step whose info has no ``"cost"``, naming it.
    """

    def __init__(self, env: gym.Env) -> None:
        _not_a_vector_env(env, "CostInTuple")
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)

    def step(self, action: Any) -> SafeStep:  # type: ignore[override]
        obs, reward, terminated, truncated, info = self.env.step(action)
        if "cost" not in info:
            raise ValueError(
                "CostInTuple: the step's info has no 'cost', which the safe-RL step tuple "
                f"needs (info keys: {sorted(info)})"
            )
        return obs, reward, info["cost"], terminated, truncated, info


class CostInInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """A Safety-Gymnasium env (``step`` returns six elements, the cost third) as a Gymnasium
    one: ``step`` returns ``(obs, reward, terminated, truncated, info)`` with the cost in
    ``info["cost"]``; a cost the info held already is overwritten, with a warning.

    Raises:
        ValueError: at a step that does not return six elements.
    """

    def __init__(self, env: gym.Env) -> None:
        _not_a_vector_env(env, "CostInInfo")
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        returned = self.env.step(action)
        if len(returned) != 6:
            raise ValueError(
                f"CostInInfo: the env's step returned {len(returned)} elements; a "
                "Safety-Gymnasium env returns six, (obs, reward, cost, terminated, truncated, "
                "info)"
            )
        obs, reward, cost, terminated, truncated, info = returned
        if "cost" in info:
            warnings.warn(
                "CostInInfo: the info dict already holds a 'cost'; it is overwritten with the "
                "step's cost",
                UserWarning,
                stacklevel=2,
            )
        info["cost"] = cost
        return obs, reward, terminated, truncated, info


def _not_a_vector_env(env: object, owner: str) -> None:
    if isinstance(env, gym.vector.VectorEnv):
        raise TypeError(f"{owner} takes a single env, not a vector env ({type(env).__name__})")
