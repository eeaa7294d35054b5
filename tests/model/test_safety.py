"""The min-norm filters: the closed form (10)-(11) and the sampled-data filter over a hold."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, safety
from lanekeep_env.model.barriers import Barrier

RNG = np.random.default_rng(3)
STATES = RNG.uniform([-1.0, -0.2, -0.4], [1.0, 0.2, 0.4], size=(300, 3))
NOMINAL = RNG.uniform(-1.5, 1.5, size=300)
GRID = np.linspace(-1.0, 1.0, 20001)
NAMES = list(barriers.BARRIERS)


def brute_force_min_norm(u_d, feasible_on_grid):
    """The admissible command nearest u_d on a fine grid, or None if none is feasible."""
    ok = GRID[feasible_on_grid]
    return None if ok.size == 0 else ok[np.argmin(np.abs(ok - u_d))]


def test_closed_form_cases_of_10():
    gamma, u_max = 1.0, 10.0
    # L_g h < 0: min(u_d, u_s); L_g h > 0: max(u_d, u_s); L_g h = 0: u_d.
    negative = Barrier(h=0.1, lf=-1.0, lg=-2.0)  # u_s = -(lf + gamma h)/lg = -0.45
    assert safety.safety_filter(0.3, negative, gamma, u_max).u == pytest.approx(-0.45)
    assert safety.safety_filter(-0.6, negative, gamma, u_max).u == -0.6
    positive = Barrier(h=0.1, lf=-1.0, lg=2.0)  # u_s = 0.45
    assert safety.safety_filter(0.3, positive, gamma, u_max).u == pytest.approx(0.45)
    assert safety.safety_filter(0.6, positive, gamma, u_max).u == 0.6
    flat = Barrier(h=0.1, lf=-1.0, lg=0.0)
    out = safety.safety_filter(0.3, flat, gamma, u_max)
    assert out.u == 0.3 and out.singular and not out.active


@pytest.mark.parametrize("name", NAMES)
def test_closed_form_is_the_min_norm_solution_of_9(name, params):
    method = barriers.BARRIERS[name]
    for state, u_d in zip(STATES, NOMINAL, strict=True):
        b = method.with_lie(state, params)
        out = safety.safety_filter(u_d, b, params.gamma, 1.0)
        expected = brute_force_min_norm(u_d, b.lf + b.lg * GRID >= -params.gamma * b.h)
        assert out.singular == (expected is None)
        if expected is not None:
            assert b.lf + b.lg * out.u >= -params.gamma * b.h - 1e-12
            assert out.u == pytest.approx(expected, abs=2e-4)
        assert abs(out.u) <= 1.0 and math.isfinite(out.u)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_barrier_after_hold_is_the_barrier_of_the_predicted_state(name, dt, params):
    p = params if name != "cbf" else Params(xi=0.0)
    value = barriers.BARRIERS[name].value
    for state in STATES[:30]:
        q = safety.barrier_after_hold(value, state, p, dt)
        for u in (-0.7, 0.0, 0.3, 1.0):
            direct = value(dynamics.step(state, u, p, dt), p)
            assert q.a2 * u * u + q.a1 * u + q.a0 == pytest.approx(direct, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_every_barrier_is_concave_over_a_hold(name, params):
    for dt in (0.001, 0.01, 0.1):
        assert safety.hold(barriers.BARRIERS[name].value, params, dt).curvature < 0


@pytest.mark.parametrize("name", NAMES)
def test_sampled_filter_is_the_min_norm_command_meeting_the_hold_condition(name, params):
    dt = 0.05
    value = barriers.BARRIERS[name].value
    for state, u_d in zip(STATES, NOMINAL, strict=True):
        h_now, out = safety.sampled_filter_command(value, state, u_d, params, 1.0, dt)
        floor = math.exp(-params.gamma * dt) * h_now
        next_h = value(dynamics.step(np.tile(state, (GRID.size, 1)), GRID, params, dt), params)
        expected = brute_force_min_norm(u_d, next_h >= floor)
        assert out.singular == (expected is None)
        if expected is None:  # the best the car can do: the admissible maximiser
            sent = value(dynamics.step(state, out.u, params, dt), params)
            assert sent == pytest.approx(next_h.max(), abs=1e-9)
        else:
            assert value(dynamics.step(state, out.u, params, dt), params) >= floor - 1e-12
            assert out.u == pytest.approx(expected, abs=2e-4)


@pytest.mark.parametrize("name", ["cbf", "lccbf", "bscbf"])
def test_sampled_filter_tends_to_the_closed_form_as_dt_shrinks(name, params):
    method = barriers.BARRIERS[name]
    p = params if name != "cbf" else Params(xi=0.0)
    gaps = []
    for dt in (1e-3, 1e-4):
        worst = 0.0
        for state, u_d in zip(STATES, NOMINAL, strict=True):
            continuous = safety.safety_filter(u_d, method.with_lie(state, p), p.gamma, 1.0)
            if continuous.singular:
                continue
            sampled = safety.sampled_filter_command(method.value, state, u_d, p, 1.0, dt)[1]
            worst = max(worst, abs(sampled.u - continuous.u))
        gaps.append(worst)
    assert gaps[1] < 0.2 * gaps[0] and gaps[1] < 0.05


@pytest.mark.parametrize("dt", [None, 0.02])
@pytest.mark.parametrize("name", NAMES)
def test_batch_equals_loop(name, dt, params):
    method = barriers.BARRIERS[name]
    h, out = safety.filter_command(method, STATES, NOMINAL, params, 1.0, dt)
    for i, (state, u_d) in enumerate(zip(STATES, NOMINAL, strict=True)):
        h_i, out_i = safety.filter_command(method, state, float(u_d), params, 1.0, dt)
        assert h[i] == pytest.approx(h_i, abs=1e-15)
        assert out.u[i] == pytest.approx(out_i.u, abs=1e-12)
        assert bool(out.active[i]) == out_i.active and bool(out.singular[i]) == out_i.singular


@given(
    state=st.tuples(st.floats(-3, 3), st.floats(-1, 1), st.floats(-1, 1)),
    u_d=st.floats(-100, 100),
    name=st.sampled_from(NAMES),
    sampled=st.booleans(),
)
def test_the_filters_always_send_a_finite_admissible_command(state, u_d, name, sampled):
    _, out = safety.filter_command(
        barriers.BARRIERS[name], np.array(state), u_d, Params(), 1.0, 0.01 if sampled else None
    )
    assert math.isfinite(out.u) and abs(out.u) <= 1.0
