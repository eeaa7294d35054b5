"""``gym.make(EnvSpec.from_json(env.spec.to_json()))`` rebuilds the same env: every named road,
road objects and every plant option, stepped side by side."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import EnvSpec

from lanekeep_env.road import Road
from lanekeep_env.road.named import ROAD_NAMES, RandomRoads, curve

CASES: dict[str, dict[str, Any]] = {
    **{f"road={name}": {"road": name} for name in ROAD_NAMES},
    "road=curve(50)": {"road": curve(radius=50)},
    "road=Road": {"road": Road(s=[0.0, 20.0, 50.0], kappa=[0.0, 0.01, -0.01], name="mine")},
    "road=RandomRoads": {"road": RandomRoads(kappa_max=0.02)},
    "curvature_preview": {"road": "s-curve", "curvature_preview": (5.0, 10.0)},
    "model=kinematic": {"model": "kinematic"},
    "model=dynamic, wet": {"model": "dynamic", "tyres": "wet", "V": 20.0},
    "steer_rate_max": {"steer_rate_max": 1.0},
    "disturbance": {"disturbance": 0.2},
    "disturbance on yaw rate": {
        "disturbance": {"amplitude": 0.05, "channel": "yaw_rate", "profile": "constant"}
    },
    "obs_noise": {"obs_noise": (0.01, 0.002, 0.01)},
    "randomize": {"randomize": {"l": (2.5, 3.5), "xi": (0.2, 0.4)}},
    "everything": {"dt": 0.05, "init_set": "lccbf", "time_limit": 5.0, "xi": 0.4},
}


def trajectory(env: gym.Env, steps: int = 40) -> np.ndarray:
    obs, _ = env.reset(seed=7)
    seen = [obs]
    commands = np.random.default_rng(0).uniform(-1, 1, size=(steps, 1)).astype(np.float32)
    for command in commands:
        obs, _, terminated, truncated, _ = env.step(command)
        seen.append(obs)
        if terminated or truncated:
            break
    return np.array(seen)


@pytest.mark.parametrize("kwargs", list(CASES.values()), ids=list(CASES))
def test_the_spec_round_trips_through_json_to_the_same_env(kwargs):
    env = gym.make("LaneKeepLag-v0", **kwargs)
    again = gym.make(EnvSpec.from_json(env.spec.to_json()))
    assert again.unwrapped.course.spec == env.unwrapped.course.spec
    assert again.unwrapped.plant == env.unwrapped.plant
    np.testing.assert_array_equal(trajectory(again), trajectory(env))


@pytest.mark.parametrize("name", ["road=curve(50)", "randomize", "model=dynamic, wet"])
def test_the_vector_env_spec_round_trips_too(name):
    make = {"vectorization_mode": "vector_entry_point"}
    env = gym.make_vec("LaneKeepLag-v0", 2, **make, **CASES[name])
    spec = EnvSpec.from_json(env.spec.to_json())
    again = gym.make_vec(spec, 2, **make)
    assert again.unwrapped.settings.plant == env.unwrapped.settings.plant
    commands = np.full((2, 1), 0.4, dtype=np.float32)
    np.testing.assert_array_equal(again.reset(seed=3)[0], env.reset(seed=3)[0])
    np.testing.assert_array_equal(again.step(commands)[0], env.step(commands)[0])
