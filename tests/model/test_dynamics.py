"""The exact discretisation and the kinematic integration against fine-step references."""

import numpy as np
import pytest

from lanekeep_env.core.params import Params
from lanekeep_env.model import dynamics
from tests.reference import rk4

RNG = np.random.default_rng(2)
STATES = RNG.uniform([-1.0, -0.2, -0.5], [1.0, 0.2, 0.5], size=(30, 3))
COMMANDS = RNG.uniform(-1.0, 1.0, size=30)


@pytest.mark.parametrize("xi", [0.3, 0.05, 1.0])
@pytest.mark.parametrize("dt", [0.01, 0.05, 0.1])
def test_exact_discretisation_matches_fine_rk4(xi, dt):
    p = Params(xi=xi)
    for state, u in zip(STATES, COMMANDS, strict=True):
        exact = dynamics.step(state, u, p, dt)
        np.testing.assert_allclose(exact, rk4(state, u, p, dt, substeps=400), rtol=0, atol=1e-11)


@pytest.mark.parametrize("xi", [0.3, 0.02])
@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_kinematic_model_matches_fine_rk4(xi, dt):
    p = Params(xi=xi)
    for state, u in zip(STATES, COMMANDS, strict=True):
        state = state * [1, 5, 1]  # yaw up to 1 rad, where sin(psi) and psi differ
        got = dynamics.step(state, u, p, dt, model="kinematic")
        expected = rk4(state, u, p, dt, substeps=400, model="kinematic")
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-10)


def test_lag_free_model_is_the_closed_form_of_2():
    p = Params(xi=0.0)
    dt = 0.05
    for (y, psi, e), u in zip(STATES, COMMANDS, strict=True):
        expected = [
            y + p.V * psi * dt + p.V**2 * u * dt**2 / (2 * p.l),
            psi + p.V * u * dt / p.l,
            u,  # with no lag, the steering is the command
        ]
        np.testing.assert_allclose(dynamics.step([y, psi, e], u, p, dt), expected, atol=1e-14)


def test_small_lag_tends_to_lag_free():
    state, u, dt = STATES[0], COMMANDS[0], 0.01
    near = dynamics.step(state, u, Params(xi=1e-6), dt)  # the shortest lag Params takes
    np.testing.assert_allclose(near, dynamics.step(state, u, Params(xi=0.0), dt), atol=1e-5)


def simulate(state, commands, p, dt, model):
    for u in commands:
        state = dynamics.step(state, u, p, dt, model)
    return state


def test_kinematic_agrees_with_linear_for_small_angles(params):
    commands = 0.002 * np.sin(np.linspace(0, 6, 200))
    small = np.array([0.1, 0.005, 0.0])
    lin = simulate(small, commands, params, 0.01, "linear")
    kin = simulate(small, commands, params, 0.01, "kinematic")
    np.testing.assert_allclose(kin, lin, atol=1e-5)  # (psi - sin psi) ~ psi^3/6 ~ 4e-8
    # ... and visibly disagrees at large yaw, so the check above can fail.
    large = np.array([0.1, 0.4, 0.0])
    lin = simulate(large, commands, params, 0.01, "linear")
    kin = simulate(large, commands, params, 0.01, "kinematic")
    assert abs(kin[0] - lin[0]) > 1e-2


@pytest.mark.parametrize("model", dynamics.MODELS)
def test_batch_equals_loop(model, params):
    batch = dynamics.step(STATES, COMMANDS, params, 0.02, model)
    loop = np.array(
        [dynamics.step(s, u, params, 0.02, model) for s, u in zip(STATES, COMMANDS, strict=True)]
    )
    np.testing.assert_allclose(batch, loop, rtol=0, atol=1e-15)
    assert batch.shape == STATES.shape and batch.dtype == np.float64


def test_lagged_input_relaxes_towards_the_command(params):
    e_next = dynamics.step([0.0, 0.0, 0.0], 1.0, params, params.xi)[2]
    assert e_next == pytest.approx(1 - np.exp(-1))


def test_unknown_model_is_rejected(params):
    with pytest.raises(ValueError, match="model='dynamic'"):
        dynamics.step(STATES[0], 0.0, params, 0.01, model="dynamic")
