"""Where a safety filter may sit: directly on the car, with nothing between that changes a
command or an observation.

A filter reads the car's state from the unwrapped env and sends its command on to the layer it
wraps. Its guarantee is about the command the car receives, and its ``info`` describes that
command and that state; so every layer between the filter and the `LaneKeepLagEnv` must pass
the command down and the observation up unchanged. An action transform below the filter
(``RescaleAction``, ``ClipAction``, ``StickyAction``, another filter) changes the command after
the filter has made it safe: with a policy's ``[-2, 2]`` rescaled onto the car's steering limit
(``delta_max=0.3``, ``dt=0.05``), LCCBF below the rescaling let 623 violating steps through in 20
full-lock episodes, against 0 with the filter innermost (`tests/wrappers/test_placement.py`).
An observation transform
below it (``NormalizeObservation``, ``FrameStackObservation``, ``TimeAwareObservation``) leaves
the filter's guarantee intact but its observation no longer the car's, and is refused too, so
that the rule stays one: transforms go outside the filter.

A filter checks the chain when it is built and at every reset: a wrapper slipped in under it
in the middle of an episode (``filter.env = ...``) is refused at the next reset, not before: a
check at every step would put a walk down the chain into the filter's hot path. A layer
passes through when nothing is set on it in place of a method (``layer.step = ...``) and it is
one of gymnasium's and stable-baselines3's bookkeeping wrappers (`PASS_THROUGH`), a reward
wrapper that keeps `gymnasium.RewardWrapper`'s ``step``, a wrapper that overrides neither
``step`` nor ``reset``, or a class registered with `passes_through`. The check is against
mistakes, not against code that sets out to deceive it (a class that takes an allowed class's
name, a registered class that changes the command).
"""

from __future__ import annotations

from typing import Any, TypeVar

import gymnasium as gym

PASS_THROUGH = frozenset(
    {
        "gymnasium.wrappers.common.TimeLimit",
        "gymnasium.wrappers.common.OrderEnforcing",
        "gymnasium.wrappers.common.PassiveEnvChecker",
        "gymnasium.wrappers.common.RecordEpisodeStatistics",
        "gymnasium.wrappers.rendering.RecordVideo",
        "gymnasium.wrappers.rendering.RenderCollection",
        "gymnasium.wrappers.rendering.HumanRendering",
        "gymnasium.wrappers.stateful_reward.NormalizeReward",
        "gymnasium.wrappers.vector.stateful_reward.NormalizeReward",
        "gymnasium.wrappers.vector.common.RecordEpisodeStatistics",
        "stable_baselines3.common.monitor.Monitor",
        # The same wrappers where gymnasium 0.28 has them (OmniSafe's environment runs it).
        "gymnasium.wrappers.time_limit.TimeLimit",
        "gymnasium.wrappers.order_enforcing.OrderEnforcing",
        "gymnasium.wrappers.env_checker.PassiveEnvChecker",
        "gymnasium.wrappers.record_episode_statistics.RecordEpisodeStatistics",
        "gymnasium.wrappers.record_video.RecordVideo",
        "gymnasium.wrappers.render_collection.RenderCollection",
        "gymnasium.wrappers.human_rendering.HumanRendering",
        "gymnasium.wrappers.normalize.NormalizeReward",
    }
)
"""The wrappers, by qualified class name, that pass commands and observations through."""

HOOKS = ("step", "reset", "action", "actions", "observation", "observations")
"""What a layer may not have set on itself (``layer.step = ...``), whatever its class."""
_REGISTERED: set[type] = set()
Layer = TypeVar("Layer", bound=type)


def passes_through(cls: Layer) -> Layer:
    """Register a wrapper class of your own (a logger, a recorder) as passing the command and
    the observation through unchanged, so that a filter may sit above it; usable as a class
    decorator. The filter then trusts it: register only what changes neither."""
    if not isinstance(cls, type):
        raise TypeError(f"passes_through takes a wrapper class, got {cls!r}")
    _REGISTERED.add(cls)
    return cls


def layers_below(env: Any) -> list[Any]:
    """The wrappers from ``env`` down to (not including) the env they wrap last."""
    chain = []
    while hasattr(env, "env") and env is not getattr(env, "unwrapped", env):
        chain.append(env)
        env = env.env
    return chain


def check_place(env: Any, owner: str, vector: bool = False) -> None:
    """Refuse, with a ValueError that says where ``owner`` belongs, an ``env`` whose wrappers
    hold a layer that may change the car's command or observation; and, with a TypeError, a
    vector env given to a single-env filter or the other way round."""
    if isinstance(env, gym.vector.VectorEnv) and not vector:
        raise TypeError(
            f"{owner} filters one env; for a vector env use wrappers.vector.{owner}, e.g. "
            f'wrappers.vector.{owner}(gymnasium.make_vec("LaneKeepLag-v0", num_envs=8))'
        )
    if isinstance(env, gym.Env) and vector:
        raise TypeError(
            f"{owner} filters a vector env; for one env use wrappers.filters.{owner}, e.g. "
            f'wrappers.{owner}(gymnasium.make("LaneKeepLag-v0"))'
        )
    chain = layers_below(env)
    for layer in chain:
        if not _passes(layer, vector):
            raise ValueError(_misplaced(owner, layer, chain, env.unwrapped, vector))


def _passes(layer: Any, vector: bool) -> bool:
    if any(hook in vars(layer) for hook in HOOKS):  # a method replaced on the instance
        return False
    cls = type(layer)
    if cls in _REGISTERED or f"{cls.__module__}.{cls.__qualname__}" in PASS_THROUGH:
        return True
    if vector:
        transforms: tuple[type, ...] = (
            gym.vector.VectorActionWrapper,
            gym.vector.VectorObservationWrapper,
        )
        rewards: type = gym.vector.VectorRewardWrapper
        base: type = gym.vector.VectorWrapper
    else:
        transforms = (gym.ActionWrapper, gym.ObservationWrapper)
        rewards, base = gym.RewardWrapper, gym.Wrapper
    if isinstance(layer, transforms):
        return False
    own = rewards if isinstance(layer, rewards) else base
    return all(getattr(cls, name) is getattr(own, name) for name in ("step", "reset"))


def _misplaced(owner: str, layer: Any, chain: list[Any], car: Any, vector: bool) -> str:
    names = " -> ".join([owner, *(type(w).__name__ for w in chain), type(car).__name__])
    make = (
        'gymnasium.make_vec("LaneKeepLag-v0", ...)'
        if vector
        else 'gymnasium.make("LaneKeepLag-v0")'
    )
    kind = type(layer).__name__
    if hasattr(layer, "design") and hasattr(layer, "decide"):  # another safety filter
        return (
            f"{owner} wraps another safety filter, {kind} ({names}), which would change its "
            f"command after it was made safe: put one filter on a car, {owner}({make})"
        )
    return (
        f"{owner} must wrap the car directly, with no wrapper between that may change its "
        f"command or observation; {kind} lies between ({names}). Put the filter innermost: "
        f"{kind}({owner}({make}), ...). A wrapper of your own that changes neither can be "
        "registered with wrappers.passes_through"
    )
