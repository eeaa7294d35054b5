"""The filter of a barrier quadratic in the lagged state of a linear plant
(`lanekeep_env.model.linear_filter`): model (3) as its instance, batches, the sampled condition,
the Lie derivatives, and the barriers it refuses."""

import math

import numpy as np
import pytest

from lanekeep_env.core.linalg import discretise, expm
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, safety, tyre_lane, vehicle
from lanekeep_env.model.linear import lane_barrier
from lanekeep_env.model.linear_filter import (
    QuadraticFilter,
    bscbf_filter,
    lccbf_filter,
    prediction_rows,
)
from lanekeep_env.model.vehicle import TYRES

P = Params()
U_MAX = 1.0
LAG = 2  # e's place in (y_R, psi, e[, v, r])
HOLDS = [None, 0.01, 0.05]


def model_3_filter(barrier: str, p: Params, dt: float | None) -> QuadraticFilter:
    """The general construction on model (3) with the lane CBF (13)."""
    A, B = vehicle.continuous_model(p, None, "lateral_velocity")
    args = {"gamma": p.gamma, "u_max": U_MAX, "dt": dt}
    if barrier == "lccbf":
        return lccbf_filter(A, B[:, 0], LAG, p.xi, lane_barrier(p), **args)
    gain = np.array([p.k_y, p.k_psi])
    return bscbf_filter(A, B[:, 0], LAG, lane_barrier(p), gain, p.mu, **args)


def model_3_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """States in and around the lane, and nominal commands in and beyond the limit."""
    states = rng.uniform(-1.0, 1.0, (n, 3)) * [1.7, 0.3, U_MAX]
    return states, rng.uniform(-1.5, 1.5, n)


def tyre_filters():
    """The tyre-model filters, continuous and sampled, at two speeds, dry and wet."""
    for barrier in tyre_lane.TYRE_BARRIERS:
        for tyres in sorted(TYRES):
            for V in (5.0, 20.0):
                for dt in HOLDS:
                    p = Params(V=V)
                    yield (
                        f"{barrier}-{tyres}-{V}-{dt}",
                        tyre_lane.tyre_model_filter(barrier, p, TYRES[tyres], U_MAX, dt),
                    )


TYRE_FILTERS = dict(tyre_filters())


def tyre_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    states = rng.uniform(-1.0, 1.0, (n, 5)) * [0.8, 0.15, U_MAX, 0.5, 0.5]
    return states, rng.uniform(-1.5, 1.5, n)


# Model (3) as an instance ------------------------------------------------------------------


@pytest.mark.parametrize("barrier", ["lccbf", "bscbf"])
@pytest.mark.parametrize("dt", HOLDS)
@pytest.mark.parametrize("p", [P, Params(V=25.0, xi=0.1), Params(V=5.0, xi=0.6, mu=0.5)])
def test_on_model_3_the_filter_is_todays(barrier, dt, p):
    states, u_d = model_3_states(np.random.default_rng(0), 2000)
    h, out = model_3_filter(barrier, p, dt).apply(states, u_d)
    h_today, today = safety.filter_command(barriers.BARRIERS[barrier], states, u_d, p, U_MAX, dt)
    np.testing.assert_allclose(h, h_today, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.u, today.u, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out.active, today.active)
    np.testing.assert_array_equal(out.singular, today.singular)
    assert 0 < np.sum(out.active) < len(states)  # the batch has both kinds
    if barrier == "bscbf":
        assert np.any(out.singular)  # and states beyond the set


@pytest.mark.parametrize("barrier", ["lccbf", "bscbf"])
def test_on_model_3_the_lie_derivatives_are_todays(barrier):
    states, _ = model_3_states(np.random.default_rng(1), 500)
    ours = model_3_filter(barrier, P, None).with_lie(states)
    theirs = barriers.BARRIERS[barrier].with_lie(states, P)
    for mine, today in zip(ours, theirs, strict=True):
        np.testing.assert_allclose(mine, today, rtol=0, atol=1e-12)


def test_on_model_3_a_single_state_gives_floats_as_today():
    state, u_d = np.array([0.4, -0.05, 0.2]), 0.9
    for barrier in ("lccbf", "bscbf"):
        for dt in HOLDS:
            h, out = model_3_filter(barrier, P, dt).apply(state, u_d)
            h_today, today = safety.filter_command(
                barriers.BARRIERS[barrier], state, u_d, P, U_MAX, dt
            )
            assert isinstance(h, float) and h == pytest.approx(float(h_today), abs=1e-12)
            assert float(out.u) == pytest.approx(float(today.u), abs=1e-12)
            assert bool(out.active) == bool(today.active)


# A batch is a loop of single states --------------------------------------------------------


@pytest.mark.parametrize("name", sorted(TYRE_FILTERS))
def test_a_batch_is_a_loop_of_single_states(name):
    f = TYRE_FILTERS[name]
    states, u_d = tyre_states(np.random.default_rng(2), 64)
    values, lie, (h, out) = f.value(states), f.with_lie(states), f.apply(states, u_d)
    for k in range(len(states)):
        assert f.value(states[k]) == pytest.approx(values[k], rel=1e-12, abs=1e-12)
        for many, one in zip(lie, f.with_lie(states[k]), strict=True):
            assert isinstance(one, float)
            assert one == pytest.approx(many[k], rel=1e-12, abs=1e-12)
        h_k, out_k = f.apply(states[k], float(u_d[k]))
        assert h_k == pytest.approx(h[k], rel=1e-12, abs=1e-12)
        assert float(out_k.u) == pytest.approx(out.u[k], rel=1e-12, abs=1e-12)
        assert bool(out_k.active) == bool(out.active[k])
        assert bool(out_k.singular) == bool(out.singular[k])


# The sampled condition ---------------------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in sorted(TYRE_FILTERS) if not n.endswith("None")])
def test_the_sampled_condition_is_the_barrier_one_hold_ahead(name):
    f = TYRE_FILTERS[name]
    Phi, Gamma = discretise(f.M, f.N[:, None], f.dt)
    Gamma = Gamma[:, 0]
    decay = math.exp(-f.gamma * f.dt)
    states, _ = tyre_states(np.random.default_rng(3), 20)
    for z in states:
        a2, a1, a0 = f.condition(z)
        for u in (-U_MAX, 0.3, U_MAX):
            direct = f.value(Phi @ z + Gamma * u) - decay * f.value(z)
            assert a2 * u * u + a1 * u + a0 == pytest.approx(direct, rel=1e-10, abs=1e-13)
        assert a2 == pytest.approx(float(Gamma @ f.H @ Gamma), rel=1e-12) and a2 < 0.0
    batch = f.condition(states)
    for k, z in enumerate(states):
        for many, one in zip(batch, f.condition(z), strict=True):
            assert float(np.broadcast_to(many, len(states))[k]) == pytest.approx(one, rel=1e-12)


def test_on_model_3_the_sampled_condition_is_the_direct_one_too():
    for barrier in ("lccbf", "bscbf"):
        f = model_3_filter(barrier, P, 0.05)
        Phi, Gamma = discretise(f.M, f.N[:, None], 0.05)
        for z in model_3_states(np.random.default_rng(4), 20)[0]:
            a2, a1, a0 = f.condition(z)
            for u in (-1.0, 0.0, 0.7):
                direct = f.value(Phi @ z + Gamma[:, 0] * u) - math.exp(-0.05) * f.value(z)
                assert a2 * u * u + a1 * u + a0 == pytest.approx(direct, rel=1e-10, abs=1e-13)


def test_the_sampled_filter_keeps_a_feasible_command_and_meets_the_condition_otherwise():
    f = TYRE_FILTERS["lccbf-dry-20.0-0.05"]
    states, u_d = tyre_states(np.random.default_rng(5), 400)
    _, out = f.apply(states, u_d)
    a2, a1, a0 = f.condition(states)
    kept = ~out.active & ~out.singular
    np.testing.assert_array_equal(out.u[kept], np.clip(u_d, -U_MAX, U_MAX)[kept])
    met = a2 * out.u**2 + a1 * out.u + a0
    assert np.all(met[~out.singular] >= -1e-12)
    assert np.all(np.abs(out.u) <= U_MAX)
    assert np.any(out.active) and np.any(kept)


# A barrier not concave one hold ahead ------------------------------------------------------


def test_a_barrier_convex_one_hold_ahead_is_refused():
    f = TYRE_FILTERS["lccbf-dry-20.0-None"]
    for H in (np.eye(5), -f.H):  # positive definite, and the LCCBF's own sign flipped
        with pytest.raises(ValueError, match=r"dt=0\.05 ahead is not concave in u"):
            QuadraticFilter(H, np.zeros(5), 0.0, f.M, f.N, 1.0, U_MAX, 0.05)
        QuadraticFilter(H, np.zeros(5), 0.0, f.M, f.N, 1.0, U_MAX, None)  # continuous: fine


def test_a_barrier_affine_in_the_held_command_is_refused_but_one_on_y_alone_is_not():
    f = TYRE_FILTERS["lccbf-dry-20.0-None"]
    with pytest.raises(ValueError, match=r"not concave in u \(u\^2 coefficient 0\)"):
        QuadraticFilter(np.zeros((5, 5)), np.ones(5), 0.0, f.M, f.N, 1.0, U_MAX, 0.05)
    on_y = np.zeros((5, 5))
    on_y[0, 0] = -1.0  # -y_R^2: y_R moves with u within a hold, so its u^2 term is < 0
    QuadraticFilter(on_y, np.zeros(5), 0.0, f.M, f.N, 1.0, U_MAX, 0.05)


# The Lie derivatives -----------------------------------------------------------------------


@pytest.mark.parametrize("name", [n for n in sorted(TYRE_FILTERS) if n.endswith("None")])
def test_the_lie_derivatives_are_the_rate_of_the_barrier_along_the_plant(name):
    f = TYRE_FILTERS[name]
    rng = np.random.default_rng(6)
    n = len(f.g)
    step = 1e-6  # the chassis's fastest mode is ~40 1/s at 5 m/s: the error ~ (40 step)^2
    for z in tyre_states(rng, 10)[0]:
        u = float(rng.uniform(-U_MAX, U_MAX))
        augmented = np.zeros((n + 1, n + 1))
        augmented[:n, :n], augmented[:n, n] = f.M, f.N * u

        def along(t, z=z, augmented=augmented):
            return f.value((expm(augmented * t) @ np.append(z, 1.0))[:n])

        numeric = (along(step) - along(-step)) / (2 * step)
        barrier = f.with_lie(z)
        assert barrier.h == pytest.approx(f.value(z), abs=0)
        assert numeric == pytest.approx(barrier.lf + barrier.lg * u, rel=1e-6, abs=1e-9)
        flat = (f.value(z + step * f.M @ z) - f.value(z - step * f.M @ z)) / (2 * step)
        assert flat == pytest.approx(barrier.lf, rel=1e-6, abs=1e-9)
        pushed = (f.value(z + step * f.N) - f.value(z - step * f.N)) / (2 * step)
        assert pushed == pytest.approx(barrier.lg, rel=1e-6, abs=1e-9)


def test_the_lccbf_is_the_lane_cbf_at_the_lag_ahead_prediction():
    p, tyres = Params(V=20.0), TYRES["wet"]
    f = tyre_lane.tyre_model_filter("lccbf", p, tyres, U_MAX, None)
    lane = tyre_lane.tyre_lane_cbf(p, tyres, U_MAX).barrier
    A, _ = vehicle.continuous_model(p, tyres, "lateral_velocity")
    rows = list(tyre_lane.CHASSIS)
    for z in tyre_states(np.random.default_rng(7), 20)[0]:
        ahead = (z + p.xi * A @ z)[rows]  # x + xi dx/dt, in (y_R, psi, v, r)
        assert f.value(z) == pytest.approx(float(lane.value(ahead)), rel=1e-12, abs=1e-15)
    np.testing.assert_array_equal(prediction_rows(A, LAG, p.xi), (np.eye(5) + p.xi * A)[rows])
    assert f.c == lane.d


def test_the_bscbf_is_the_lane_cbf_less_the_backstepping_gap():
    p, tyres = Params(V=20.0, mu=0.7), TYRES["dry"]
    f = tyre_lane.tyre_model_filter("bscbf", p, tyres, U_MAX, None)
    cbf = tyre_lane.tyre_lane_cbf(p, tyres, U_MAX)
    rows = list(tyre_lane.CHASSIS)
    for z in tyre_states(np.random.default_rng(8), 20)[0]:
        x = z[rows]
        gap = z[LAG] + float(cbf.gain @ x)
        expected = float(cbf.barrier.value(x)) - gap**2 / (2 * p.mu)
        assert f.value(z) == pytest.approx(expected, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("name", [n for n in sorted(TYRE_FILTERS) if not n.endswith("None")])
def test_the_sampled_command_is_the_nearest_admissible_one_a_brute_force_search_finds(name):
    """Against a search over 200,001 admissible commands: where some meets the condition, the
    filter's command meets it and is the one nearest the saturated ``u_d`` (to the grid's step);
    where none does, the filter says singular."""
    f = TYRE_FILTERS[name]
    grid = np.linspace(-U_MAX, U_MAX, 200_001)
    step = grid[1] - grid[0]
    states, u_d = tyre_states(np.random.default_rng(11), 60)
    for z, u in zip(states, u_d, strict=True):
        a2, a1, a0 = f.condition(z)
        feasible = grid[(a2 * grid + a1) * grid + a0 >= 0.0]
        _, out = f.apply(z, float(u))
        if feasible.size == 0:
            assert out.singular
            continue
        nearest = feasible[np.argmin(np.abs(feasible - np.clip(u, -U_MAX, U_MAX)))]
        assert not out.singular
        assert (a2 * out.u + a1) * out.u + a0 >= -1e-12
        assert abs(out.u - nearest) <= step
