"""The barrier math against independent derivations: finite differences, geometry, closed forms."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, lane
from tests.reference import box_corners, lagged_vector_field

RNG = np.random.default_rng(1)
STATES = RNG.uniform([-1.5, -0.3, -0.5], [1.5, 0.3, 0.5], size=(200, 3))
COMMANDS = RNG.uniform(-1.0, 1.0, size=200)
LAGGED = ["lccbf", "bscbf", "hocbf"]


def directional_derivative(fn, state, direction, eps=1e-4):
    """Central difference of ``fn`` along ``direction``: exact for the quadratic barriers here."""
    return (fn(state + eps * direction) - fn(state - eps * direction)) / (2 * eps)


@pytest.mark.parametrize("name", LAGGED)
@pytest.mark.parametrize("xi", [0.3, 0.05, 1.0])
def test_lie_derivatives_match_time_derivative_along_lagged_model(name, xi):
    p = Params(xi=xi)
    method = barriers.BARRIERS[name]
    for state, u in zip(STATES, COMMANDS, strict=True):
        rate = directional_derivative(
            lambda s: method.value(s, p), state, lagged_vector_field(state, u, p)
        )
        b = method.with_lie(state, p)
        assert b.lf + b.lg * u == pytest.approx(rate, rel=1e-7, abs=1e-9)


def test_lag_free_lie_derivatives_match_time_derivative_along_model_2(params):
    for state, u in zip(STATES, COMMANDS, strict=True):
        lag_free_field = np.array([params.V * state[1], params.V * u / params.l, 0.0])
        rate = directional_derivative(lambda s: barriers.lane_cbf(s, params), state, lag_free_field)
        b = barriers.cbf(state, params)
        assert b.lf + b.lg * u == pytest.approx(rate, rel=1e-7, abs=1e-9)


def test_lifted_lane_cbf_has_relative_degree_two(params):
    # (19): along the lagged model u does not enter dh~/dt, which is L_f h + L_g h e.
    for state in STATES[:20]:
        for u in (-1.0, 1.0):
            rate = directional_derivative(
                lambda s: barriers.lane_cbf(s, params), state, lagged_vector_field(state, u, params)
            )
            b = barriers.cbf(state, params)
            assert rate == pytest.approx(b.lf + b.lg * state[2], rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("name", ["cbf", *LAGGED])
def test_value_and_with_lie_agree(name, params):
    method = barriers.BARRIERS[name]
    for state in STATES[:20]:
        assert method.value(state, params) == pytest.approx(method.with_lie(state, params).h)


@pytest.mark.parametrize("name", ["cbf", *LAGGED])
def test_batch_equals_loop(name, params):
    method = barriers.BARRIERS[name]
    batch = method.with_lie(STATES, params)
    for field, values in zip(("h", "lf", "lg"), batch, strict=True):
        loop = [getattr(method.with_lie(s, params), field) for s in STATES]
        np.testing.assert_array_equal(values, loop)
    np.testing.assert_array_equal(
        method.value(STATES, params), [method.value(s, params) for s in STATES]
    )


def test_single_state_gives_python_floats(params):
    b = barriers.lccbf(STATES[0], params)
    assert all(type(v) is float for v in b)


def test_predicted_state_is_eq_20(params):
    y, psi, e = 0.2, 0.05, 0.1
    y_hat, psi_hat = barriers.predicted_state(np.array([y, psi, e]), params)
    assert y_hat == pytest.approx(y + params.xi * params.V * psi)
    assert psi_hat == pytest.approx(psi + params.xi * params.V * e / params.l)


def ellipse_boundary(p: Params, n: int) -> np.ndarray:
    """States with h = 0 exactly: the boundary of S, parametrised through a Cholesky factor."""
    a, b, c, d = p.lane_cbf_coefficients
    chol = np.linalg.cholesky(-np.array([[c, b / 2], [b / 2, a]]))
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    yp = np.sqrt(d) * np.linalg.solve(chol.T, np.stack([np.cos(t), np.sin(t)]))
    return np.column_stack([yp[0], yp[1], np.zeros(n)])


def test_errata_every_state_in_s_keeps_the_box_in_the_lane(params):
    boundary = ellipse_boundary(params, 4000)
    np.testing.assert_allclose(barriers.lane_cbf(boundary, params), 0.0, atol=1e-12)
    interior = np.concatenate([s * boundary for s in np.linspace(0, 1, 11)])
    corners = np.array([box_corners(s, params) for s in interior])
    assert np.abs(corners).max() < params.y_max
    # The largest corner offset on the ellipse is about 1.732 m, as docs/erratum.md says.
    assert np.abs(corners).max() == pytest.approx(1.732, abs=1e-3)


def test_errata_printed_b_would_let_a_corner_out(params):
    a, _, c, d = params.lane_cbf_coefficients
    K = (params.l + params.l_f) ** 2 + params.l_r**2
    printed_b = -2 * (params.l + params.l_f + params.l_r) / K
    ys, psis = np.meshgrid(np.linspace(-1.5, 1.5, 301), np.linspace(-0.4, 0.4, 301))
    states = np.column_stack([ys.ravel(), psis.ravel(), np.zeros(ys.size)])
    printed_h = (
        a * states[:, 1] ** 2 + printed_b * states[:, 1] * states[:, 0] + c * states[:, 0] ** 2 + d
    )
    admitted = states[printed_h >= 0]
    worst = np.abs([box_corners(s, params) for s in admitted]).max()
    assert worst - params.y_max == pytest.approx(0.4, abs=0.05)


def test_margin_is_exact_corner_geometry(params):
    states = RNG.uniform([-2, -1.5, 0], [2, 1.5, 0], size=(500, 3))
    expected = params.y_max - np.abs([box_corners(s, params) for s in states]).max(axis=1)
    np.testing.assert_allclose(lane.lane_margin(states, params), expected, atol=1e-12)


def test_hocbf_singularity_30(params):
    a, _, _, d = params.lane_cbf_coefficients
    for e in (0.01, 0.1, 0.5):
        b = barriers.hocbf(np.array([0.0, 0.0, e]), params)
        assert b.lg == 0.0
        assert b.lf == pytest.approx(2 * a * params.V**2 * e**2 / params.l**2)
        assert b.h == pytest.approx(params.gamma_ho * d)
    # A large enough e violates (7): L_F h_ho < -gamma_ho h_ho while L_G h_ho = 0.
    e_crit = np.sqrt(params.gamma_ho**2 * d * params.l**2 / (2 * params.V**2))
    b = barriers.hocbf(np.array([0.0, 0.0, 1.1 * e_crit]), params)
    assert b.lf < -params.gamma_ho * b.h


@given(
    psi_hat=st.floats(-0.3, 0.3, allow_nan=False),
    xi=st.one_of(st.just(0.0), st.floats(1e-3, 1.0)),
    V=st.floats(1.0, 40.0),
)
def test_theorem_2_lccbf_is_valid_where_lg_vanishes(psi_hat, xi, V):
    # (32)-(33): on L_G h_lc = 0, i.e. y_hat = -2a psi_hat / b, L_F h_lc >= 0.
    p = Params(xi=xi, V=V)
    a, b, _, _ = p.lane_cbf_coefficients
    y_hat = -2 * a * psi_hat / b
    # Choose psi and e so that the predicted state (20) is (y_hat, psi_hat), with psi = 0.
    state = (
        np.array([y_hat, 0.0, psi_hat * p.l / (p.xi * p.V)])
        if xi > 0
        else np.array([y_hat, psi_hat, 0.0])
    )
    lie = barriers.lccbf(state, p)
    assert abs(lie.lg) <= 1e-9 * max(1.0, abs(lie.lf))
    assert lie.lf >= -1e-12
