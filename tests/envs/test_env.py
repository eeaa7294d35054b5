"""LaneKeepLag-v0: registration, spaces, reset, step, termination, info and the checkers."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

from lanekeep_env import LaneKeepLagEnv
from lanekeep_env.model import barriers, lane


def run_python(code: str) -> str:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout


def test_make_with_module_prefix_works_in_a_fresh_process():
    out = run_python(
        "import gymnasium as gym\n"
        "env = gym.make('lanekeep_env:LaneKeepLag-v0', xi=0.5)\n"
        "print(type(env.unwrapped).__name__, env.unwrapped.params.xi)"
    )
    assert out.split() == ["LaneKeepLagEnv", "0.5"]


def test_import_pulls_no_heavy_dependency():
    out = run_python(
        "import sys, lanekeep_env, wrappers, agents\n"
        "heavy = ('torch', 'highway_env', 'pygame', 'matplotlib', 'stable_baselines3')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    assert out.strip() == "[]"


def test_make_passes_keyword_arguments():
    env = gym.make("LaneKeepLag-v0", xi=0.5, dt=0.02, V=15.0, model="kinematic")
    car = env.unwrapped
    assert (car.params.xi, car.dt, car.params.V, car.model) == (0.5, 0.02, 15.0, "kinematic")
    assert car.metadata["render_fps"] == pytest.approx(50.0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"xi": -0.3}, "xi"),
        ({"l_f": 2.8}, "l_f"),
        ({"w": 3.6}, "w"),
        ({"V": 0.0}, "V"),
        ({"dt": 0.0}, "dt"),
        ({"dt": float("nan")}, "dt"),
        ({"delta_max": 1.6}, "delta_max"),
        ({"model": "bicycle"}, "model"),
        ({"time_limit": -1.0}, "time_limit"),
        ({"init_set": "everywhere"}, "init_set"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_bad_settings_raise_value_error_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}="):
        gym.make("LaneKeepLag-v0", **kwargs)


@pytest.mark.parametrize(
    ("make", "typo", "meant"),
    [
        (lambda kw: gym.make("LaneKeepLag-v0", **kw), "xii", "xi"),
        (lambda kw: gym.make("LaneKeepLag-v0", **kw), "init_sets", "init_set"),
        (lambda kw: gym.make("LaneKeepLag-v0", **kw), "v", "V"),  # whatever the case
        (lambda kw: gym.make("LaneKeepLag-v0", **kw), "Xi", "xi"),
        (
            lambda kw: gym.make_vec("LaneKeepLag-v0", num_envs=2, **kw),
            "steer_rate",
            "steer_rate_max",
        ),
    ],
)
def test_a_typo_is_never_accepted_and_the_name_meant_is_suggested(make, typo, meant):
    with pytest.raises(TypeError, match=rf"unknown argument '{typo}' \(did you mean '{meant}'\?\)"):
        make({typo: 0.5})


def test_spaces():
    env = gym.make("LaneKeepLag-v0")
    assert env.observation_space.shape == (3,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, [-1.0])  # tan(45 deg)
    np.testing.assert_array_equal(env.action_space.high, [1.0])
    assert np.isfinite(env.observation_space.high).all()


def test_reset_to_an_exact_state():
    env = gym.make("LaneKeepLag-v0")
    obs, info = env.reset(options={"state": [0.3, -0.02, 0.1]})
    state = env.unwrapped.state
    assert state.dtype == np.float64 and state.shape == (3,)
    np.testing.assert_array_equal(state, [0.3, -0.02, 0.1])
    np.testing.assert_array_equal(obs, state.astype(np.float32))
    assert info["h"] == pytest.approx(barriers.lane_cbf(state, env.unwrapped.params))
    assert set(info) == {"h", "margin", "violation", "cost"}


@pytest.mark.parametrize(
    "state",
    [
        [0.1, 0.0],
        [[0.1, 0.0, 0.0]],
        [np.nan, 0.0, 0.0],
        [0.0, np.inf, 0.0],
        [1.2, 0.0, 0.0],
        [0.0, 0.0, 1.5],
    ],
)
def test_malformed_reset_state_raises(state):
    with pytest.raises(ValueError, match="state"):
        gym.make("LaneKeepLag-v0").reset(options={"state": state})


def test_unknown_reset_option_raises():
    with pytest.raises(ValueError, match="reset options"):
        gym.make("LaneKeepLag-v0").reset(options={"sate": [0, 0, 0]})


@pytest.mark.parametrize("init_set", lane.INIT_SETS)
def test_seeded_reset_draws_from_the_chosen_set(init_set):
    env = gym.make("LaneKeepLag-v0", init_set=init_set)
    for seed in range(20):
        env.reset(seed=seed)
        assert lane.in_init_set(init_set, env.unwrapped.state[None], env.unwrapped.params)[0]
    env.reset(seed=0, options={"init_set": "lccbf"})
    assert lane.in_init_set("lccbf", env.unwrapped.state[None], env.unwrapped.params)[0]


@pytest.mark.parametrize("action", [[np.nan], [np.inf], np.array([-np.inf], dtype=np.float32)])
def test_non_finite_action_raises_and_leaves_the_state(action):
    env = gym.make("LaneKeepLag-v0")
    env.reset(seed=0)
    before = env.unwrapped.state.copy()
    with pytest.raises(ValueError, match="finite"):
        env.step(action)
    np.testing.assert_array_equal(env.unwrapped.state, before)


def test_malformed_action_raises():
    env = gym.make("LaneKeepLag-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="one command"):
        env.step(np.zeros(2, dtype=np.float32))


def test_out_of_range_action_is_clipped_and_reported():
    env = gym.make("LaneKeepLag-v0")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([3.0], dtype=np.float32))
    assert info["clipped"] and info["u"] == 1.0
    _, _, _, _, info = env.step(np.array([0.5], dtype=np.float32))
    assert not info["clipped"] and info["u"] == 0.5


def test_step_info_and_reward():
    env = gym.make("LaneKeepLag-v0")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.array([0.2], dtype=np.float32))
    assert {"h", "margin", "violation", "cost", "clipped", "u"} <= set(info)
    assert reward == pytest.approx(
        1 - info["reward_center"] - info["reward_steer"] - info["reward_rate"]
    )
    state = env.unwrapped.state
    assert info["margin"] == pytest.approx(lane.lane_margin(state, env.unwrapped.params))
    assert info["h"] == pytest.approx(barriers.lane_cbf(state, env.unwrapped.params))


def drive_out(env):
    """Full left lock from the centre, heading out: the box leaves the lane within a second."""
    env.reset(options={"state": [0.0, 0.05, 0.0]})
    for _ in range(500):
        result = env.step(np.array([1.0], dtype=np.float32))
        if result[2] or result[4]["violation"]:
            return result
    raise AssertionError("the car never left the lane")


def test_terminates_when_a_corner_crosses_the_boundary():
    env = gym.make("LaneKeepLag-v0")
    _, _, terminated, truncated, info = drive_out(env)
    assert terminated and not truncated
    assert info["violation"] and info["cost"] == 1.0 and info["margin"] < 0


def test_violation_without_termination_for_cost_based_safe_rl():
    env = gym.make("LaneKeepLag-v0", terminate_on_violation=False)
    _, _, terminated, _, info = drive_out(env)
    assert not terminated and info["cost"] == 1.0
    _, _, terminated, _, info = env.step(np.array([1.0], dtype=np.float32))
    assert not terminated and info["violation"]


def test_truncates_at_the_time_limit():
    env = gym.make("LaneKeepLag-v0", dt=0.05, time_limit=2.0)
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    for step in range(1, 41):
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated
        assert truncated == (step == 40)


def rollout_states(seed, steps=200):
    env = gym.make("LaneKeepLag-v0", terminate_on_violation=False)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return np.array([env.step(env.action_space.sample())[0] for _ in range(steps)])


def test_seeded_runs_are_deterministic():
    np.testing.assert_array_equal(rollout_states(5), rollout_states(5))
    assert not np.array_equal(rollout_states(5), rollout_states(6))


def test_env_steps_the_shared_dynamics():
    env = LaneKeepLagEnv(xi=0.4, dt=0.03)
    env.reset(options={"state": [0.1, 0.02, -0.05]})
    from lanekeep_env.model import dynamics

    expected = dynamics.step(np.array([0.1, 0.02, -0.05]), 0.3, env.params, 0.03)
    env.step(np.array([0.3], dtype=np.float32))
    np.testing.assert_allclose(env.unwrapped.state, expected, rtol=0, atol=1e-7)


@pytest.mark.parametrize("kwargs", [{}, {"model": "kinematic", "xi": 0.0}, {"init_set": "lccbf"}])
def test_gymnasium_check_env_passes_without_warnings(kwargs):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make("LaneKeepLag-v0", **kwargs).unwrapped, skip_render_check=True)


def test_stable_baselines3_check_env_passes_without_warnings():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(LaneKeepLagEnv(), warn=True)


HIDE_RENDER_EXTRA = """
import sys
sys.modules["highway_env"] = sys.modules["pygame"] = None  # as on an install without [render]
import warnings
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import lanekeep_env
env = gym.make("LaneKeepLag-v0")
assert env.metadata["render_modes"] == [], env.metadata
with warnings.catch_warnings():
    warnings.simplefilter("error")
    check_env(env.unwrapped)  # the render check included
try:
    gym.make("LaneKeepLag-v0", render_mode="rgb_array")
except ImportError as error:
    assert "lanekeep-lag[render]" in str(error), error
else:
    raise AssertionError("render_mode without the extra was accepted")
"""


def test_without_the_render_extra_check_env_passes_its_render_check_too():
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-c", HIDE_RENDER_EXTRA], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
