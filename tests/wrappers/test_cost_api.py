"""The safe-RL step API: the cost third in the step tuple (Safety-Gymnasium's), and back into
``info["cost"]``, as Safety-Gymnasium's own conversions behave."""

import gymnasium as gym
import numpy as np
import pytest

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from wrappers import CostInInfo, CostInTuple

OUT = np.array([1.0], dtype=np.float32)  # full lock: the car leaves the lane


def lane_keep(**kwargs):
    return gym.make("LaneKeepLag-v0", terminate_on_violation=False, **kwargs)


def test_the_cost_is_the_third_element_and_stays_in_the_info():
    plain, safe = lane_keep(), CostInTuple(lane_keep())
    plain.reset(seed=3), safe.reset(seed=3)
    costs = []
    for _ in range(300):
        obs, reward, terminated, truncated, info = plain.step(OUT)
        s_obs, s_reward, cost, s_terminated, s_truncated, s_info = safe.step(OUT)
        np.testing.assert_array_equal(obs, s_obs)
        assert (reward, terminated, truncated) == (s_reward, s_terminated, s_truncated)
        assert cost == info["cost"] == s_info["cost"]
        costs.append(cost)
    assert 0.0 in costs and 1.0 in costs  # in the lane at first, out of it later


def test_back_to_gymnasium_the_cost_is_in_the_info_and_a_held_one_is_overwritten():
    class SixTuple(gym.Wrapper):  # a Safety-Gymnasium env: the cost is twice the reward
        def step(self, action):
            obs, reward, terminated, truncated, _ = self.env.step(action)
            return obs, reward, 2.0 * reward, terminated, truncated, {"other": 1}

    env = CostInInfo(SixTuple(lane_keep()))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(OUT)
    assert info == {"other": 1, "cost": 2.0 * reward}
    round_trip = CostInInfo(CostInTuple(lane_keep()))  # the info holds the cost already
    round_trip.reset(seed=0)
    with pytest.warns(UserWarning, match="already holds a 'cost'"):
        _, _, _, _, info = round_trip.step(OUT)
    assert info["cost"] in (0.0, 1.0)


def test_an_info_without_a_cost_and_a_step_of_five_are_refused_by_name():
    env = CostInTuple(gym.make("CartPole-v1"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="info has no 'cost'"):
        env.step(0)
    five = CostInInfo(gym.make("CartPole-v1"))
    five.reset(seed=0)
    with pytest.raises(ValueError, match="returned 5 elements"):
        five.step(0)


def test_a_vector_env_is_refused():
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=2, vectorization_mode="vector_entry_point")
    for wrapper in (CostInTuple, CostInInfo):
        with pytest.raises(TypeError, match="takes a single env"):
            wrapper(venv)


def test_the_spec_records_the_wrapper():
    env = CostInTuple(lane_keep())
    assert gym.make(env.spec).step.__self__.__class__ is CostInTuple


def test_the_filter_goes_inside_it():
    from wrappers import LCCBFFilter

    with pytest.raises(ValueError, match="CostInTuple lies between"):
        LCCBFFilter(CostInTuple(lane_keep()))
    env = CostInTuple(LCCBFFilter(lane_keep()))
    env.reset(seed=0)
    assert len(env.step(OUT)) == 6
