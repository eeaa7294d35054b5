"""The matrix exponential and the exact hold (`lanekeep_env.core.linalg`) against scipy."""

import numpy as np
import pytest

from lanekeep_env.core.linalg import discretise, expm


def test_expm_matches_scipy():
    linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(0)
    for scale in (1e-3, 1.0, 30.0):
        M = rng.normal(size=(4, 6, 6)) * scale
        expected = np.array([linalg.expm(m) for m in M])
        np.testing.assert_allclose(expm(M), expected, rtol=1e-11, atol=1e-13)


def test_the_hold_of_a_scalar_system_is_its_closed_form():
    a, b, dt = -2.0, 3.0, 0.1  # dz/dt = a z + b w: Phi = e^{a dt}, Gamma = b (e^{a dt} - 1) / a
    Phi, Gamma = discretise(np.array([[a]]), np.array([[b]]), dt)
    assert Phi[0, 0] == pytest.approx(np.exp(a * dt), rel=1e-14)
    assert Gamma[0, 0] == pytest.approx(b * np.expm1(a * dt) / a, rel=1e-13)
