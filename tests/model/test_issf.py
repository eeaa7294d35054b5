"""The tunable input-to-state-safe term: its slope against numerical derivatives, its invariant
floor against the closed form and the theorem on model (3), the sampled filter's floor, and
every bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, every_instant, hold_bounds, issf, lane, safety
from lanekeep_env.model.design import design_filter
from lanekeep_env.model.design_json import from_json, to_json

U_MAX = 1.0


@pytest.mark.parametrize("channel", ["lateral_velocity", "yaw_rate"])
def test_the_slope_is_the_barriers_derivative_along_the_channel(channel):
    p, value = Params(), barriers.lccbf_value
    form = hold_bounds.quadratic_form(value, p)
    x = lane.sample_initial_states("lccbf", 50, np.random.default_rng(0), p, U_MAX)
    slope = issf.channel_slope(form.Q, form.q, tuple(x.T), issf.channel_index(channel))
    unit = np.array([1.0, 0.0, 0.0] if channel == "lateral_velocity" else [0.0, 1.0, 0.0])
    step = 1e-6
    numeric = (value(x + step * unit, p) - value(x - step * unit, p)) / (2 * step)
    np.testing.assert_allclose(slope, numeric, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("bound", [0.0, 0.1, 0.5, 2.0])
def test_the_floor_is_the_closed_form_at_constant_epsilon_and_shallower_with_lam(bound):
    gamma, constant = 1.0, issf.Issf(0.1, 0.0)
    assert issf.invariant_floor(bound, constant, gamma) == pytest.approx(
        -0.1 * bound**2 / 4, abs=1e-15
    )
    tuned = issf.Issf(0.1, 50.0)
    floor = issf.invariant_floor(bound, tuned, gamma)
    assert -0.1 * bound**2 / 4 <= floor <= 0.0
    residual = gamma * floor + 0.1 * math.exp(50.0 * floor) * bound**2 / 4
    assert abs(residual) <= 1e-12


@settings(max_examples=10, deadline=None)
@given(
    epsilon=st.floats(0.01, 1.0),
    lam=st.floats(0.0, 50.0),
    size=st.floats(0.0, 1.0),
    channel=st.sampled_from(["lateral_velocity", "yaw_rate"]),
    seed=st.integers(0, 2**16),
)
def test_theorem_the_floor_holds_in_continuous_time_on_model_3(epsilon, lam, size, channel, seed):
    """Euler at 0.1 ms on model (3) under the disturbance of its worst sign on either channel,
    with the paper's instantaneous filter (10)-(11) on the condition (ISSf) (its `L_f B` less
    the term) and a wide steering limit: while no update is singular, h_lc stays above
    B*(D), for D up to 0.5 m/s or 0.15 rad/s."""
    clean, worst, floor = continuous_run(epsilon, lam, size, channel, seed)
    if (
        clean.any()
    ):  # where every start went singular (a large term on the yaw rate) it says nothing
        assert worst >= floor - 1e-5


def test_the_continuous_property_is_not_empty():
    assert continuous_run(0.1, 0.0, 1.0, "lateral_velocity", 0)[0].all()
    assert continuous_run(0.1, 0.0, 0.5, "yaw_rate", 0)[0].any()


def continuous_run(epsilon: float, lam: float, size: float, channel: str, seed: int) -> tuple:
    """`(clean, min h_lc of the clean starts, B*(D))` of the property's episodes."""
    bound = size * (0.5 if channel == "lateral_velocity" else 0.15)
    p, term, method = Params(), issf.Issf(epsilon, lam, channel), barriers.BARRIERS["lccbf"]
    form = hold_bounds.quadratic_form(method.value, p)
    floor = issf.invariant_floor(bound, term, p.gamma)
    x = lane.sample_initial_states("lccbf", 20, np.random.default_rng(seed), p, U_MAX)
    h, worst, clean = 1e-4, np.inf, np.ones(len(x), dtype=bool)
    for _ in range(round(1.5 / h)):
        barrier = method.with_lie(x, p)
        slope = issf.channel_slope(form.Q, form.q, tuple(x.T), issf.channel_index(channel))
        rise = issf.term(slope, barrier.h, term.epsilon, term.lam)
        shifted = barrier._replace(lf=barrier.lf - rise)
        out = safety.safety_filter(np.full(len(x), 1.5), shifted, p.gamma, 5.0)
        clean &= ~out.singular
        d = -bound * np.sign(slope)  # the gust that lowers B the most
        _, psi, e = x.T
        lateral, yaw = (d, 0.0) if channel == "lateral_velocity" else (0.0, d)
        rates = [p.V * psi + lateral, p.V * e / p.l + yaw, (out.u - e) / p.xi]
        x = x + h * np.column_stack(rates)
        worst = min(worst, float(np.min(method.value(x[clean], p), initial=np.inf)))
    return clean, worst, floor


def test_the_sampled_filter_raises_its_floor_by_the_term():
    p, value, dt, count = Params(), barriers.lccbf_value, 0.05, 8
    term = issf.Issf(0.1, 0.0)
    x = lane.sample_initial_states("lccbf", 200, np.random.default_rng(2), p, U_MAX)
    u_d = np.full(len(x), 1.5)
    _, plain = every_instant.every_instant_command(value, x, u_d, p, U_MAX, dt, count)
    _, robust = every_instant.every_instant_command(value, x, u_d, p, U_MAX, dt, count, robust=term)
    kept = ~plain.singular & ~robust.singular  # a smaller interval: nearer the centre, if any
    assert np.all(robust.u[kept] <= plain.u[kept] + 1e-12) and kept.sum() > 150
    assert np.any(robust.u[kept] < plain.u[kept] - 1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"issf_epsilon": 0.1}, "issf_epsilon=0.1 needs instants="),
        ({"issf_epsilon": 0.0, "instants": 5}, "issf_epsilon=0.0: must lie in"),
        ({"issf_epsilon": -1.0, "instants": 5}, "issf_epsilon=-1.0"),
        ({"issf_epsilon": float("nan"), "instants": 5}, "issf_epsilon=nan"),
        ({"issf_epsilon": 0.1, "issf_lambda": -1.0, "instants": 5}, "issf_lambda=-1.0"),
        ({"issf_lambda": 2.0, "instants": 5}, "issf_lambda=2.0 needs issf_epsilon"),
        ({"issf_lambda": -1.0}, "issf_lambda=-1.0: must lie in"),
        (
            {"issf_epsilon": 0.1, "disturbance_bound": 0.1, "instants": 5},
            "give one or the other",
        ),
        (
            {"issf_epsilon": 0.1, "disturbance_channel": "wind", "instants": 5},
            "disturbance_channel='wind'",
        ),
    ],
)
def test_a_bad_term_is_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs)


def test_the_design_round_trips_through_json_and_a_bad_form_is_refused():
    design = design_filter(
        "lccbf",
        Params(),
        0.01,
        U_MAX,
        instants=5,
        issf_epsilon=0.1,
        issf_lambda=20.0,
        disturbance_channel="yaw_rate",
    )
    assert design.issf == issf.Issf(0.1, 20.0, "yaw_rate")
    assert from_json(to_json(design)) == design
    form = to_json(design)
    with pytest.raises(TypeError, match="'eps'"):
        from_json({**form, "issf": {"eps": 0.1}})
    with pytest.raises(ValueError, match=r"issf_epsilon=0\.0"):
        from_json({**form, "issf": {**form["issf"], "epsilon": 0.0}})
