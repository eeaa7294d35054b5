"""The disturbance a filter is given: its buffer, its own set as a lane narrowing, its checks."""

import dataclasses

import numpy as np
import pytest

from lanekeep_env.core.limits import DISTURBANCE_MAX
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, gusts, lane
from lanekeep_env.model.design import design_filter

U_MAX = 1.0


@pytest.mark.parametrize("channel", ["lateral_velocity", "yaw_rate"])
def test_the_buffer_is_the_largest_rate_a_disturbance_gives_h_on_the_ellipse(channel):
    p, gust = Params(), gusts.Gust(channel, 0.3)
    a, b, c, d = p.lane_cbf_coefficients
    angle = np.linspace(0.0, 2.0 * np.pi, 200001)
    # Points of the ellipse h = 0, by bisection along rays from its centre.
    direction = np.stack([np.cos(angle), 0.2 * np.sin(angle)], axis=1)
    quadratic = -(c * direction[:, 0] ** 2 + b * direction[:, 0] * direction[:, 1])
    quadratic -= a * direction[:, 1] ** 2
    y, psi = (direction * np.sqrt(d / quadratic)[:, None]).T
    rate = 2 * c * y + b * psi if channel == "lateral_velocity" else b * y + 2 * a * psi
    expected = p.xi * gust.bound * np.max(np.abs(rate))
    assert gusts.buffer(p, gust) == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("size", [2, 3, 5])
def test_the_ellipse_buffer_is_the_largest_rate_on_any_ellipse(size):
    """`gusts.ellipse_buffer`, which model (3)'s buffer and the tyre model's share, against
    the largest ``xi D |dh/dx . E|`` on 200,000 points of a random ellipse's boundary, and
    attained at the point along ``E``."""
    rng = np.random.default_rng(size)
    root = rng.normal(size=(size, size))
    X, level, column = root @ root.T + 0.1 * np.eye(size), 0.37, rng.normal(size=size)
    xi, bound = 0.3, 0.7
    directions = rng.normal(size=(200_000, size))
    x = directions * np.sqrt(level / np.einsum("na,ab,nb->n", directions, X, directions))[:, None]
    sampled = xi * bound * np.max(np.abs(-2.0 * x @ X @ column))
    c_D = gusts.ellipse_buffer(X, level, column, xi, bound)
    assert sampled <= c_D * (1 + 1e-12) and sampled >= 0.95 * c_D
    peak = column * np.sqrt(level / (column @ X @ column))
    assert xi * bound * abs(2.0 * peak @ X @ column) == pytest.approx(c_D, rel=1e-12)


@pytest.mark.parametrize("floor", [0.0, 1e-4, 0.01, 0.05])
def test_the_start_margin_lowers_both_barriers_by_the_floor(floor):
    p = Params()
    narrowed = dataclasses.replace(p, y_max=p.y_max - gusts.start_margin(p, floor))
    x = np.random.default_rng(0).uniform([-1, -0.2, -0.5], [1, 0.2, 0.5], (500, 3))
    for value in (barriers.lane_cbf, barriers.lccbf_value):
        np.testing.assert_allclose(value(x, narrowed), value(x, p) - floor, atol=1e-14)


def test_states_drawn_in_the_narrowed_lane_lie_in_the_floor_set():
    p, floor = Params(), 0.02
    narrowed = dataclasses.replace(p, y_max=p.y_max - gusts.start_margin(p, floor))
    x = lane.sample_initial_states("lccbf", 2000, np.random.default_rng(1), narrowed, U_MAX)
    assert np.min(barriers.lccbf_value(x, p)) >= floor - 1e-12
    assert np.min(barriers.lane_cbf(x, p)) >= floor - 1e-12


@pytest.mark.parametrize("floor", [-1e-3, 0.0537175, 1.0])
def test_a_floor_that_leaves_no_state_is_refused(floor):
    with pytest.raises(ValueError, match="leaves no state of S_lc"):
        gusts.start_margin(Params(), floor)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"disturbance_bound": -0.1, "instants": 8}, "disturbance_bound=-0.1: must lie in"),
        ({"disturbance_bound": DISTURBANCE_MAX * 2, "instants": 8}, "disturbance_bound=20"),
        ({"disturbance_bound": float("nan"), "instants": 8}, "disturbance_bound=nan"),
        ({"disturbance_bound": 0.1}, "disturbance_bound=0.1 needs instants="),
        ({"disturbance_channel": "yaw_rate", "instants": 8}, "needs a disturbance_bound > 0"),
        (
            {"disturbance_channel": "yaw_rate", "disturbance_bound": 0.0, "instants": 8},
            "needs a disturbance_bound > 0 .or issf_epsilon=",
        ),
        (
            {"disturbance_bound": 0.1, "disturbance_channel": "wind", "instants": 8},
            "disturbance_channel='wind'",
        ),
        ({"disturbance_bound": 1.0, "instants": 5}, "leaves no state"),
    ],
)
def test_a_bad_disturbance_is_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs)


@pytest.mark.parametrize("barrier", ["bscbf", "hocbf"])
def test_only_lccbf_and_the_lag_free_cbf_take_a_bound(barrier):
    with pytest.raises(ValueError, match=f"built for lccbf and cbf, not '{barrier}'"):
        design_filter(barrier, Params(), 0.01, U_MAX, instants=8, disturbance_bound=0.1)


@pytest.mark.parametrize(
    ("dt", "count", "bound", "advice"),
    [
        (
            0.01,
            5,
            1.01,
            "the buffer c_D = 0.0542 alone reaches d, so no number of instants or "
            "hold can help: give a smaller bound$",
        ),
        (0.01, 5, 1.0, "; give more instants, a shorter dt or a smaller bound$"),
        (1.0, 1024, 0.9967, "; give a shorter dt or a smaller bound$"),  # the most instants
        (
            1.0,
            2,
            0.0,
            "instants=2 at dt=1.0 leaves no state: .*; give more instants or a shorter dt$",
        ),
    ],
)
def test_a_design_without_a_state_is_refused_with_what_can_help(dt, count, bound, advice):
    """Model (3): only a smaller bound where the buffer alone reaches d; else more instants
    (below the most), a shorter hold, or a smaller bound where one was given."""
    with pytest.raises(ValueError, match=advice):
        design_filter("lccbf", Params(), dt, U_MAX, instants=count, disturbance_bound=bound)
    if count == 1024:  # a shorter hold serves it, as the advice says
        assert design_filter("lccbf", Params(), 0.2, U_MAX, instants=count, disturbance_bound=bound)


def test_the_lag_free_cbf_keeps_no_buffer():
    design = design_filter("cbf", Params(), 0.01, U_MAX, instants=8, disturbance_bound=0.2)
    assert design.gust == gusts.Gust("lateral_velocity", 0.2)
    assert gusts.buffer(design.params, design.gust) == 0.0  # its design has xi = 0
