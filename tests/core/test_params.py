import math

import numpy as np
import pytest

from lanekeep_env.core.params import Params

TABLE_I = {
    "l": 2.7,
    "l_f": 0.9,
    "l_r": 0.7,
    "w": 1.8,
    "V": 10.0,
    "xi": 0.3,
    "y_max": 1.75,
    "gamma": 1.0,
    "gamma_ho": 1.0,
    "mu": 1.0,
    "k_y": 0.8,
    "k_psi": 2.0,
    "P_y": 0.007,
    "P_psi": 0.27,
}


def test_defaults_are_table_i():
    p = Params()
    assert {name: getattr(p, name) for name in TABLE_I} == TABLE_I


@pytest.mark.parametrize(
    ("name", "value", "rule"),
    [
        ("l", 0.0, "> 0"),
        ("l", -2.7, "> 0"),
        ("l_f", 0.0, "> 0"),
        ("l_r", -0.1, "> 0"),
        ("w", 0.0, "> 0"),
        ("y_max", 0.0, "> 0"),
        ("V", 0.0, "> 0"),
        ("V", -10.0, "> 0"),
        ("xi", -0.1, "must be 0"),
        ("xi", 1e-300, ">= 1e-06 s"),
        ("mu", 1e-300, "> 1e-06"),
        ("gamma", 0.0, "> 1e-06 1/s"),
        ("gamma_ho", -1.0, "> 1e-06"),
        ("mu", 0.0, "> 1e-06"),
        ("l_f", 3.0, "< l"),
        ("l_r", 2.7, "< l"),
        ("w", 3.5, "< 2*y_max"),
        ("xi", math.nan, "finite"),
        ("V", math.inf, "finite"),
        ("k_y", -0.8, "> 1e-06"),
        ("V", 1e200, "<= 100 m/s"),
        ("y_max", 1e200, "<= 100 m"),
        ("xi", 11.0, "<= 10 s"),
    ],
)
def test_invalid_value_names_parameter_value_and_rule(name, value, rule):
    with pytest.raises(ValueError) as excinfo:
        Params(**{name: value})
    message = str(excinfo.value)
    assert message.startswith(f"{name}={value!r}")
    assert rule in message


@pytest.mark.parametrize(("name", "value"), [("k_y", "0.8"), ("P_y", True), ("l", None)])
def test_a_value_that_is_not_a_number_is_a_type_error(name, value):
    with pytest.raises(TypeError, match=f"^{name}=.*must be a real number"):
        Params(**{name: value})


def test_numbers_of_numpys_types_are_numbers():
    p = Params(l=np.float32(2.7), V=np.int64(12), xi=np.float64(0.2))
    assert (p.l, p.V, p.xi) == (pytest.approx(2.7), 12.0, 0.2)
    assert all(type(getattr(p, name)) is float for name in ("l", "V", "xi"))


def test_l_plus_l_f_greater_than_l_r_is_checked():
    # l_r < l already implies it, so only the combined rule can be the reported one here.
    with pytest.raises(ValueError, match="l_r"):
        Params(l=1.0, l_f=0.1, l_r=1.05)


def test_xi_zero_is_the_lag_free_model():
    assert Params(xi=0).xi == 0.0


def test_typo_is_rejected():
    with pytest.raises(TypeError):
        Params(xii=0.3)  # type: ignore[call-arg]


def test_equal_params_hash_equal_and_are_frozen():
    assert hash(Params(xi=0.5)) == hash(Params(xi=0.5))
    assert Params(xi=0.5) != Params()
    with pytest.raises(AttributeError):
        Params().xi = 0.1  # type: ignore[misc]


def test_corrected_b_and_identity_33():
    p = Params()
    a, b, c, d = p.lane_cbf_coefficients
    front, K = p.l + p.l_f, (p.l + p.l_f) ** 2 + p.l_r**2
    assert a == -1.0
    assert b == pytest.approx(-2 * (front - p.l_r) / K)  # docs/erratum.md, not l + l_f + l_r
    assert c == pytest.approx(-2 / K)
    assert d == pytest.approx((2 * p.y_max - p.w) ** 2 / (4 * K))
    assert b - 4 * a * c / b == pytest.approx(2 * (front + p.l_r) ** 2 / (K * (front - p.l_r)))
    assert 4 * a * c > b**2  # the Hessian (37) is negative definite
