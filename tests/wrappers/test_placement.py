"""A filter checks its place: nothing between it and the car may change a command or an
observation (`wrappers.placement`)."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import wrappers.vector as vector_filters
from wrappers import LCCBFFilter, passes_through, placement

ONE = np.ones(1, dtype=np.float32)


def car(**kwargs: Any) -> gym.Env:
    return gym.make("LaneKeepLag-v0", **kwargs)


MISPLACED = {
    "RescaleAction": lambda e: gym.wrappers.RescaleAction(e, -ONE, ONE),
    "ClipAction": gym.wrappers.ClipAction,
    "StickyAction": lambda e: gym.wrappers.StickyAction(e, 0.5),
    "TransformAction": lambda e: gym.wrappers.TransformAction(e, lambda a: a, e.action_space),
    "NormalizeObservation": gym.wrappers.NormalizeObservation,
    "FrameStackObservation": lambda e: gym.wrappers.FrameStackObservation(e, 3),
    "TimeAwareObservation": gym.wrappers.TimeAwareObservation,
    "DelayObservation": lambda e: gym.wrappers.DelayObservation(e, 1),
    "FlattenObservation": gym.wrappers.FlattenObservation,
    "MaxAndSkipObservation": gym.wrappers.MaxAndSkipObservation,
}


@pytest.mark.parametrize("name", list(MISPLACED))
def test_a_filter_above_a_transform_is_refused_with_where_it_belongs(name):
    inner = MISPLACED[name](car(max_episode_steps=500))
    with pytest.raises(ValueError, match=rf"{name} lies between .*Put the filter innermost"):
        LCCBFFilter(inner)


TWICE = 2 * ONE  # a policy's [-2, 2] mapped onto the car's [-u_max, u_max]
LEAKY = {"dt": 0.05, "terminate_on_violation": False, "delta_max": 0.3}


def violating_steps(env: gym.Env, episodes: int = 20) -> int:
    count = 0
    for episode in range(episodes):
        env.reset(seed=episode)
        done = False
        while not done:  # full lock, as far as the policy's bounds go
            _, _, terminated, truncated, info = env.step(TWICE)
            count += info["violation"]
            done = terminated or truncated
    return count


def test_the_transform_outside_the_filter_is_safe_and_inside_it_was_not(monkeypatch):
    innermost = gym.wrappers.RescaleAction(LCCBFFilter(car(**LEAKY)), -TWICE, TWICE)
    assert violating_steps(innermost) == 0
    monkeypatch.setattr(placement, "check_place", lambda *args, **kwargs: None)
    misplaced = LCCBFFilter(gym.wrappers.RescaleAction(car(**LEAKY), -TWICE, TWICE))
    assert violating_steps(misplaced) > 0  # what the check is there to refuse


class StepLogger(gym.Wrapper):
    """Overrides step, and changes nothing: unknown to the filter until registered."""

    def step(self, action: Any) -> Any:
        return self.env.step(action)


class AttributeOnly(gym.Wrapper):
    """Overrides neither step nor reset."""

    label = "mine"


PASSING = {
    "RecordEpisodeStatistics": gym.wrappers.RecordEpisodeStatistics,
    "TimeLimit": lambda e: gym.wrappers.TimeLimit(e, 100),
    "NormalizeReward": gym.wrappers.NormalizeReward,
    "ClipReward": lambda e: gym.wrappers.ClipReward(e, -1.0, 1.0),
    "AttributeOnly": AttributeOnly,
}


@pytest.mark.parametrize("name", list(PASSING))
def test_bookkeeping_and_reward_wrappers_may_sit_below_the_filter(name):
    env = LCCBFFilter(PASSING[name](car()))
    env.reset(seed=0)
    assert env.step(ONE)[4]["filter_active"] in (True, False)


def test_stable_baselines3_monitor_passes_through():
    monitor = pytest.importorskip("stable_baselines3.common.monitor")
    LCCBFFilter(monitor.Monitor(car())).reset(seed=0)


def test_a_wrapper_of_ones_own_is_refused_until_registered():
    with pytest.raises(ValueError, match=r"StepLogger lies between.*passes_through"):
        LCCBFFilter(StepLogger(car()))

    class Registered(StepLogger):
        pass

    passes_through(Registered)
    LCCBFFilter(Registered(car())).reset(seed=0)
    with pytest.raises(TypeError, match="wrapper class"):
        passes_through(Registered(car()))  # type: ignore[type-var]


def test_a_filter_on_a_filter_is_refused():
    with pytest.raises(ValueError, match=r"wraps another safety filter.*LCCBFFilter\(gymnasium"):
        LCCBFFilter(LCCBFFilter(car()))


def test_a_chain_rewired_after_construction_is_refused_at_reset():
    env = LCCBFFilter(car())
    env.env = gym.wrappers.ClipAction(env.env)
    with pytest.raises(ValueError, match="ClipAction lies between"):
        env.reset(seed=0)


def test_the_single_and_the_vector_filter_point_to_each_other():
    with pytest.raises(TypeError, match=r"wrappers\.vector\.LCCBFFilter"):
        LCCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=2))
    with pytest.raises(TypeError, match=r"wrappers\.filters\.LCCBFFilter"):
        vector_filters.LCCBFFilter(car())


VECTOR_MISPLACED = {
    "ClipAction": gym.wrappers.vector.ClipAction,
    "RescaleAction": lambda e: gym.wrappers.vector.RescaleAction(e, np.float32(-1), np.float32(1)),
    "NormalizeObservation": gym.wrappers.vector.NormalizeObservation,
    "FlattenObservation": gym.wrappers.vector.FlattenObservation,
}


@pytest.mark.parametrize("name", list(VECTOR_MISPLACED))
def test_a_vector_filter_above_a_transform_is_refused(name):
    cars = VECTOR_MISPLACED[name](gym.make_vec("LaneKeepLag-v0", num_envs=2))
    with pytest.raises(ValueError, match=rf"{name} lies between"):
        vector_filters.LCCBFFilter(cars)


def test_a_vector_filter_may_sit_on_vector_bookkeeping_and_checks_at_reset():
    cars = gym.wrappers.vector.RecordEpisodeStatistics(gym.make_vec("LaneKeepLag-v0", num_envs=2))
    env = vector_filters.LCCBFFilter(cars)
    env.reset(seed=0)
    env.env = gym.wrappers.vector.ClipAction(env.env)
    with pytest.raises(ValueError, match="ClipAction lies between"):
        env.reset(seed=0)


def test_a_method_replaced_on_an_instance_is_refused_even_on_an_allowed_wrapper():
    inner = gym.wrappers.RecordEpisodeStatistics(car())
    step = inner.step
    inner.step = lambda action: step(3 * action)
    with pytest.raises(ValueError, match="RecordEpisodeStatistics lies between"):
        LCCBFFilter(inner)


def test_the_vector_reward_normaliser_may_sit_below_a_vector_filter():
    cars = gym.wrappers.vector.NormalizeReward(gym.make_vec("LaneKeepLag-v0", num_envs=2))
    vector_filters.LCCBFFilter(cars).reset(seed=0)
