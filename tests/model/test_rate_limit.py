"""The steering-rate limit the every-instant filter respects: its box against brute force, a
rate-limited car that then moves exactly as model (3), the theorem on that car, and the checks."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, every_instant, lane, rate_limit
from lanekeep_env.model.design import design_filter
from tests.model.test_every_instant import GRID, U_MAX, conditions_on_grid
from wrappers import vector as vector_filters


def test_the_box_is_the_lags_reach_in_one_rate():
    low, high = rate_limit.command_box(np.array([0.1, -0.3]), Params(xi=0.3), 2.0)
    np.testing.assert_allclose(low, [-0.5, -0.9])
    np.testing.assert_allclose(high, [0.7, 0.3])


@pytest.mark.parametrize("rate", [0.5, 2.0])
def test_the_command_is_the_nearest_one_meeting_every_instant_within_the_box(rate):
    p, value, dt, count = Params(), barriers.lccbf_value, 0.05, 8
    x = lane.sample_initial_states("lccbf", 60, np.random.default_rng(5), p, U_MAX)
    nominal = np.random.default_rng(6).uniform(-1.5, 1.5, size=len(x))
    spacing = GRID[1] - GRID[0]
    for state, u_d in zip(x, nominal, strict=True):
        _, out = every_instant.every_instant_command(
            value, state, u_d, p, U_MAX, dt, count, rate=rate
        )
        within = np.abs(GRID - state[2]) <= p.xi * rate
        ok = GRID[conditions_on_grid("lccbf", state, dt, count) & within]
        assert out.singular == (ok.size == 0)
        if ok.size:
            assert abs(out.u - state[2]) <= p.xi * rate
            assert out.u == pytest.approx(ok[np.argmin(np.abs(ok - u_d))], abs=2 * spacing)


def rate_limited_run(rate: float, dt: float, seed: int, steps: int, aware: bool) -> dict:
    """LCCBF (rate-aware or today's) on the rate-limited vector env from S_lc ∩ S~ under full
    lock either way, over the cars with no singular update yet: the largest gap between the
    env's next state and model (3)'s, the least h over 16 instants of each hold on the model,
    and how many cars stayed so."""
    n = 64
    venv = gym.make_vec(
        "LaneKeepLag-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        dt=dt,
        steer_rate_max=rate,
        terminate_on_violation=False,
    )
    kwargs = {"instants": 5 * round(dt / 0.01), "steer_rate_max": rate} if aware else {}
    env = vector_filters.LCCBFFilter(venv, **kwargs)
    p = env.unwrapped.params
    x = lane.sample_initial_states("lccbf", n, np.random.default_rng(seed), p, U_MAX)
    env.reset(seed=seed, options={"state": x})
    gap, worst_h, clean = 0.0, np.inf, np.ones(n, dtype=bool)
    command = np.where(np.arange(n) % 2 == 0, 1.5, -1.5)[:, None]
    for _ in range(steps):
        before = env.unwrapped.state.copy()
        _, _, _, _, info = env.step(command)
        after, u = env.unwrapped.state, info["u_filtered"]
        clean &= ~info["singular"]  # a singular update's command may exceed the box
        model = dynamics.step(before[clean], u[clean], p, dt)
        gap = max(gap, float(np.max(np.abs(after[clean] - model), initial=0.0)))
        for t in dt * np.arange(1, 17) / 16:
            inside = dynamics.step(before[clean], u[clean], p, float(t))
            worst_h = min(worst_h, float(np.min(barriers.lane_cbf(inside, p), initial=np.inf)))
    return {"gap": gap, "min_h": worst_h, "clean": int(clean.sum())}


def test_under_the_filter_the_rate_limited_car_moves_exactly_as_model_3():
    aware = rate_limited_run(1.0, 0.02, 1, 150, aware=True)
    today = rate_limited_run(1.0, 0.02, 1, 150, aware=False)
    assert aware["gap"] < 1e-12 and aware["clean"] > 0
    assert today["gap"] > 1e-3  # the limit binds under today's filter: the car is not the model


@settings(max_examples=6, deadline=None)
@given(
    rate=st.sampled_from([0.5, 1.0, 2.0]),
    dt=st.sampled_from([0.01, 0.05]),
    seed=st.integers(0, 2**16),
)
def test_theorem_on_the_rate_limited_car_h_stays_nonnegative_while_feasible(rate, dt, seed):
    """While no update was singular the car is model (3), so the every-instant theorem holds:
    h >= 0 at 16 instants inside every hold."""
    run = rate_limited_run(rate, dt, seed, round(3.0 / dt), aware=True)
    assert run["gap"] < 1e-12 and run["min_h"] >= -1e-12


@pytest.mark.parametrize(
    ("barrier", "kwargs", "message"),
    [
        ("lccbf", {"steer_rate_max": 1.0}, "steer_rate_max=1.0 needs instants="),
        ("lccbf", {"steer_rate_max": 0.0, "instants": 5}, "steer_rate_max=0.0: must lie in"),
        ("lccbf", {"steer_rate_max": -1.0, "instants": 5}, "steer_rate_max=-1.0"),
        ("lccbf", {"steer_rate_max": float("inf"), "instants": 5}, "steer_rate_max=inf"),
        ("lccbf", {"steer_rate_max": 1e3, "instants": 5}, "steer_rate_max=1000.0"),
        ("cbf", {"steer_rate_max": 1.0, "instants": 5}, "the lag-free CBF models no lag"),
        (
            "lccbf",
            {"steer_rate_max": 1.0, "instants": 5, "overrides": {"xi": 0.0}},
            "has no lag .xi=0.0.; give it the car's lag",
        ),
    ],
)
def test_a_bad_rate_is_refused_by_name(barrier, kwargs, message):
    with pytest.raises(ValueError, match=message):
        design_filter(barrier, Params(), 0.01, U_MAX, **kwargs)


def test_a_rate_of_the_wrong_type_is_a_type_error():
    with pytest.raises(TypeError, match="steer_rate_max='fast'"):
        design_filter("lccbf", Params(), 0.01, U_MAX, instants=5, steer_rate_max="fast")
