"""The lag compensation of any linear plant (`lanekeep_env.model.linear`): the identity
``dx^/dt = A x^ + B u``, its exact hold, and model (3) as its first instance."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, safety
from lanekeep_env.model.linear import (
    LinearPlant,
    QuadraticBarrier,
    lag_compensating,
    lane_barrier,
    lane_plant,
    sampled_condition,
    zero_order_hold,
)

P = Params()


def random_plant(rng: np.random.Generator, n: int) -> LinearPlant:
    return LinearPlant(rng.normal(size=(n, n)), rng.normal(size=n), float(rng.uniform(0.05, 1)))


@pytest.mark.parametrize("n", [1, 2, 4, 6])
def test_the_prediction_obeys_the_lag_free_plant_driven_by_the_command(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        plant = random_plant(rng, n)
        M, N = plant.lagged()
        z, u = rng.normal(size=n + 1), float(rng.normal())
        P_ = plant.projection()
        along = P_ @ (M @ z + N * u)  # d/dt of x^ = P z, along the lagged plant
        np.testing.assert_allclose(along, plant.A @ (P_ @ z) + plant.B * u, rtol=0, atol=1e-12)
        np.testing.assert_allclose(P_ @ z, plant.prediction(z[:n], z[n]), rtol=0, atol=1e-14)


def test_the_identity_holds_along_an_exact_trajectory_too():
    rng = np.random.default_rng(7)
    plant, u, z = random_plant(rng, 3), 0.4, rng.normal(size=4)
    P_, t, step = plant.projection(), 0.3, 1e-5

    def predicted(s: float):
        Phi, Gamma = zero_order_hold(plant, s)
        return P_ @ (Phi @ z + Gamma * u)

    ahead = [predicted(s) for s in (t - step, t, t + step)]
    rate = (ahead[2] - ahead[0]) / (2 * step)  # central difference, error ~ step^2
    np.testing.assert_allclose(rate, plant.A @ ahead[1] + plant.B * u, rtol=0, atol=1e-8)


def test_the_hold_is_the_matrix_exponential():
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(3)
    for dt in (0.01, 0.05, 0.5):
        plant = random_plant(rng, 4)
        M, N = plant.lagged()
        block = np.zeros((6, 6))
        block[:5, :5], block[:5, 5] = M * dt, N * dt
        exact = linalg.expm(block)
        Phi, Gamma = zero_order_hold(plant, dt)
        np.testing.assert_allclose(Phi, exact[:5, :5], rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(Gamma, exact[:5, 5], rtol=1e-12, atol=1e-13)


def test_on_model_3_the_hold_is_the_closed_form_one():
    for dt in (0.01, 0.05, 0.2):
        Phi, Gamma = dynamics.zoh(P, dt)
        general = zero_order_hold(lane_plant(P), dt)
        np.testing.assert_allclose(general[0], Phi, rtol=0, atol=1e-13)
        np.testing.assert_allclose(general[1], Gamma, rtol=0, atol=1e-13)


states = st.tuples(
    st.floats(-1.7, 1.7), st.floats(-0.4, 0.4), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)
)


@settings(max_examples=200, deadline=None)
@given(states, st.floats(0.05, 0.6), st.floats(5.0, 30.0))
def test_on_model_3_the_construction_is_the_papers_lccbf(state, xi, V):
    y, psi, e, u_d = state
    p = Params(xi=xi, V=V)
    general = lag_compensating(lane_plant(p), lane_barrier(p), [y, psi], e)
    paper = barriers.lccbf(np.array([y, psi, e]), p)
    for ours, theirs in zip(general, paper, strict=True):
        assert ours == pytest.approx(float(theirs), rel=1e-12, abs=1e-12)
    ours_u = safety.safety_filter(u_d, general, p.gamma, 1.0)
    theirs_u = safety.safety_filter(u_d, paper, p.gamma, 1.0)
    assert float(ours_u.u) == pytest.approx(float(theirs_u.u), rel=1e-10, abs=1e-12)
    assert bool(ours_u.singular) == bool(theirs_u.singular)


@settings(max_examples=200, deadline=None)
@given(states, st.sampled_from([0.01, 0.05, 0.1]))
def test_on_model_3_the_sampled_condition_is_todays(state, dt):
    y, psi, e, u_d = state
    z = np.array([y, psi, e])
    ours = sampled_condition(lane_plant(P), lane_barrier(P), z, dt, P.gamma)
    a2, a1, a0 = safety.barrier_after_hold(barriers.lccbf_value, z, P, dt)
    floor = math.exp(-P.gamma * dt) * float(barriers.lccbf_value(z, P))
    theirs = (float(a2), float(a1), float(a0) - floor)
    for mine, today in zip(ours, theirs, strict=True):
        assert mine == pytest.approx(today, rel=1e-9, abs=1e-11)
    assert ours.a2 <= 0.0  # concave: the clipped-u_d filter applies
    general = safety.nearest_feasible(u_d, ours, 1.0)
    _, sampled = safety.sampled_filter_command(barriers.lccbf_value, z, u_d, P, 1.0, dt)
    if not bool(sampled.active):  # today's keeps a feasible u_d outright; so does the general
        assert float(general.u) == pytest.approx(max(-1.0, min(1.0, u_d)), abs=1e-9)
    else:
        assert float(general.u) == pytest.approx(float(sampled.u), abs=1e-7)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: LinearPlant(np.eye(2), np.ones(2), 0.0), "xi=0.0: must be > 0"),
        (lambda: LinearPlant(np.ones((2, 3)), np.ones(2), 0.3), "must be square"),
        (lambda: LinearPlant(np.eye(2), np.ones(3), 0.3), "a vector of its size"),
        (lambda: LinearPlant(np.full((2, 2), np.inf), np.ones(2), 0.3), "finite"),
    ],
)
def test_a_plant_the_construction_cannot_serve_is_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


cars = st.tuples(
    st.floats(1.0, 6.0), st.floats(0.05, 0.95), st.floats(0.05, 0.95), st.floats(0.05, 1.0)
)


@settings(max_examples=200, deadline=None)
@given(cars, st.floats(2.0, 40.0), st.floats(0.01, 0.5))
def test_the_lane_cbf_is_concave_in_the_held_command_for_every_car(car, V, dt):
    l, front, rear, xi = car  # the overhangs as fractions of the wheelbase, as Params needs
    p = Params(l=l, l_f=front * l, l_r=rear * l, xi=xi, V=V)
    assert np.linalg.eigvalsh(lane_barrier(p).Q).max() < 0.0  # negative definite
    assert sampled_condition(lane_plant(p), lane_barrier(p), np.zeros(3), dt, 1.0).a2 < 0.0


def test_a_batch_is_a_loop_of_single_states():
    rng = np.random.default_rng(11)
    plant = random_plant(rng, 4)
    Q = rng.normal(size=(4, 4))
    h = QuadraticBarrier((Q + Q.T) / 2, rng.normal(size=4), 0.3)
    x, e = rng.normal(size=(64, 4)), rng.normal(size=64)
    batch = lag_compensating(plant, h, x, e)
    for k in range(64):
        single = lag_compensating(plant, h, x[k], e[k])
        for many, one in zip(batch, single, strict=True):
            assert many[k] == pytest.approx(float(one), rel=1e-13, abs=1e-13)


@pytest.mark.parametrize(
    ("Q", "q", "d", "message"),
    [
        (np.array([[0.0, 1.0], [0.0, 0.0]]), np.zeros(2), 0.0, "must be symmetric"),
        (np.eye(2), np.zeros(3), 0.0, "a vector of its size"),
        (np.eye(2), np.zeros(2), np.nan, "finite"),
    ],
)
def test_a_bad_barrier_is_refused(Q, q, d, message):
    with pytest.raises(ValueError, match=message):
        QuadraticBarrier(Q, q, d)


def test_a_barrier_convex_in_the_held_command_is_refused():
    convex = QuadraticBarrier(np.eye(2), np.zeros(2), -1.0)
    with pytest.raises(ValueError, match="convex in u"):
        sampled_condition(lane_plant(P), convex, np.zeros(3), 0.05, 1.0)
