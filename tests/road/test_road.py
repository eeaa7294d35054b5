"""Road geometry against numerical integration, the lane-narrowing bound, and bad roads."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env import road
from lanekeep_env.core.params import Params
from lanekeep_env.model import curved, lane
from lanekeep_env.road import named as roads
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import RandomRoads

P = Params()
ROADS = [
    roads.curve(radius=50.0),
    roads.s_curve(),
    roads.spiral(),
    roads.curve_jump(radius=200.0),
    RandomRoads(kappa_max=0.02, kappa_rate_max=2e-3).draw(np.random.default_rng(1), 150.0),
]


def _dense(rd: Road, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """K1 and K2 by the trapezoid rule on a fine grid from 0."""
    kappa = np.asarray(road.curvature(rd, s))
    k1 = np.concatenate([[0.0], np.cumsum((kappa[1:] + kappa[:-1]) / 2 * np.diff(s))])
    k2 = np.concatenate([[0.0], np.cumsum((k1[1:] + k1[:-1]) / 2 * np.diff(s))])
    return k1, k2


@pytest.mark.parametrize("rd", ROADS, ids=lambda r: r.name)
def test_heading_and_its_integral_match_numerical_integration(rd: Road) -> None:
    s = np.linspace(0.0, 140.0, 1_400_001)
    k1, k2 = _dense(rd, s)
    assert np.allclose(road.heading(rd, s), k1, atol=1e-8)
    assert np.allclose(road.heading_integral(rd, s), k2, atol=1e-6)


def test_curvature_is_linear_between_breakpoints_and_constant_beyond() -> None:
    rd = Road(np.array([0.0, 10.0, 30.0]), np.array([0.0, 0.01, -0.01]))
    assert road.curvature(rd, 5.0) == pytest.approx(0.005)
    assert road.curvature(rd, 20.0) == pytest.approx(0.0)
    assert road.curvature(rd, 1e4) == pytest.approx(-0.01)
    assert road.curvature(rd, -3.0) == 0.0 and road.curvature_slope(rd, -3.0) == 0.0
    assert road.curvature_slope(rd, 10.0) == pytest.approx(-0.001)  # the segment ahead
    assert road.heading(rd, -2.0) == 0.0  # an arc of the first curvature before s = 0


def test_the_constant_stretch_is_the_arc_or_straight_around_s() -> None:
    """A straight, a clothoid, an arc, then the arc's curvature for ever; and a road that
    starts on a clothoid, whose stretch before s = 0 ends at 0."""
    rd = Road(np.array([0.0, 10.0, 30.0, 60.0]), np.array([0.0, 0.0, 0.02, 0.02]))
    s = np.array([-5.0, 4.0, 20.0, 45.0, 1e4])
    expected = [
        [0.0, -math.inf, 10.0],  # the arc before 0 joins the first straight
        [0.0, -math.inf, 10.0],
        [0.0, math.inf, -math.inf],  # a clothoid (its start's curvature): no stretch
        [0.02, 30.0, 60.0],
        [0.02, 60.0, math.inf],  # beyond the last breakpoint
    ]
    assert np.array(road.constant_stretch(rd.s, rd.table, s)).T.tolist() == expected
    clothoid_first = Road(np.array([0.0, 10.0]), np.array([0.0, 0.01]))
    assert road.constant_stretch(clothoid_first.s, clothoid_first.table, -1.0)[1:] == (
        -math.inf,
        0.0,
    )
    batch = Road(rd.s, np.stack([rd.kappa, -rd.kappa]))
    kappa, low, high = road.constant_stretch(batch.s, batch.table, np.array([45.0, 45.0]))
    assert kappa.tolist() == [0.02, -0.02] and low.tolist() == [30.0] * 2 == (high - 30).tolist()


def test_a_float_and_an_array_give_the_same_numbers() -> None:
    rd = ROADS[1]
    s = np.linspace(-5.0, 130.0, 97)
    for fn in (road.curvature, road.curvature_slope, road.heading, road.heading_integral):
        assert np.array_equal(fn(rd, s), [fn(rd, float(x)) for x in s])


def test_a_batch_of_roads_reads_each_car_its_own_row() -> None:
    roads = RandomRoads().draw(np.random.default_rng(3), 200.0, n=5)
    s = np.linspace(0.0, 180.0, 5)
    for fn in (road.curvature, road.heading, road.heading_integral):
        assert np.allclose(fn(roads, s), [fn(roads.row(i), float(s[i])) for i in range(5)])


def test_hold_offset_is_the_small_angle_model_integrated() -> None:
    rd = ROADS[0]
    for s0 in (5.0, 9.99, 29.5, 60.0):
        ds = 1.0
        t = np.linspace(0.0, ds, 200_001)
        kappa = np.asarray(road.curvature(rd, s0 + t))
        dpsi = -np.concatenate([[0.0], np.cumsum((kappa[1:] + kappa[:-1]) / 2 * np.diff(t))])
        dy = np.trapezoid(dpsi, t)
        assert road.hold_offset(rd, s0, ds) == pytest.approx((dy, dpsi[-1]), abs=1e-10)


def test_random_roads_are_seeded_continuous_and_bounded() -> None:
    spec = RandomRoads(kappa_max=0.015, kappa_rate_max=1e-3, cell=5.0)
    a, b = (spec.draw(np.random.default_rng(7), 300.0) for _ in range(2))
    assert a == b and a != spec.draw(np.random.default_rng(8), 300.0)
    short, long = np.random.default_rng(7), np.random.default_rng(7)
    longer = spec.draw(long, 600.0)
    assert np.array_equal(longer.kappa[: len(a.kappa)], a.kappa)  # a longer road extends it
    spec.draw(short, 300.0)
    assert spec.draw(short, 300.0) == spec.draw(long, 300.0)  # and the next road is the same
    assert a.max_curvature <= 0.015 and a.max_curvature_slope <= 1e-3 + 1e-15
    assert a.kappa[0] == a.kappa[1] == 0.0  # a straight start
    assert a.s[-1] >= 300.0
    assert pickle.loads(pickle.dumps(a)) == a


@settings(max_examples=60, deadline=None)
@given(
    kappa_max=st.floats(0.002, 0.05),
    y=st.floats(-1.0, 1.0),
    psi=st.floats(-0.2, 0.2),
    seed=st.integers(0, 2**16),
)
def test_the_narrowed_straight_lane_keeps_every_corner_in_the_curved_one(
    kappa_max: float, y: float, psi: float, seed: int
) -> None:
    """lane_narrowing: a box inside the straight lane narrowed by delta is inside the curve."""
    spec = RandomRoads(kappa_max=kappa_max, kappa_rate_max=0.01, cell=5.0, arc=0.0)
    rd = spec.draw(np.random.default_rng(seed), 200.0)
    narrowed = Params(y_max=P.y_max - road.lane_narrowing(P, kappa_max))
    s = np.random.default_rng(seed).uniform(0.0, 150.0)
    if lane.lane_margin((y, psi, 0.0), narrowed) >= 0:
        assert curved.road_margin((y, psi, 0.0), s, P, rd) >= 0


def test_the_narrowing_is_the_sagitta_and_vanishes_on_a_straight_road() -> None:
    assert road.lane_narrowing(P, 0.0) == 0.0
    reach = math.hypot(P.l + P.l_f, P.w / 2)
    assert road.lane_narrowing(P, 0.01) == pytest.approx(reach**2 / (2 * (100 - P.y_max)), rel=1e-3)


@pytest.mark.parametrize(
    ("s", "kappa", "error", "message"),
    [
        ([0.0, 5.0, 5.0], [0.0, 0.01, 0.0], ValueError, "must increase"),
        ([0.0, 5.0, 3.0], [0.0, 0.01, 0.0], ValueError, "must increase"),
        ([1.0, 5.0], [0.0, 0.01], ValueError, "starts at s = 0"),
        ([0.0, math.nan], [0.0, 0.01], ValueError, "finite"),
        ([0.0, 5.0], [0.0, math.inf], ValueError, "finite"),
        ([0.0, 5.0], [0.0, 0.5], ValueError, "radius of at least"),
        ([0.0, 1e-9, 10.0], [0.0, 0.01, 0.01], ValueError, "dkappa/ds"),
        ([0.0, 5.0], [0.0], ValueError, "shape"),
        ([], [], ValueError, "breakpoints"),
        ([0.0, "x"], [0.0, 0.0], TypeError, "real numbers"),
        (["0", "10"], ["0", "0.01"], TypeError, "real numbers"),
        ([False, True], [False, False], TypeError, "real numbers"),
        (None, None, TypeError, "real numbers"),
        ([0.0, [1.0, 2.0]], [0.0, 0.0], ValueError, "real numbers"),
    ],
)
def test_a_bad_road_is_refused_by_name(s: list, kappa: list, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        Road(s, kappa)  # type: ignore[arg-type]


def test_a_road_takes_a_string_for_a_name() -> None:
    with pytest.raises(TypeError, match="name"):
        Road([0.0], [0.0], 5)  # type: ignore[arg-type]


def test_a_batch_replaces_only_the_rows_it_is_given() -> None:
    roads = RandomRoads().draw(np.random.default_rng(0), 100.0, n=4)
    fresh = RandomRoads().draw(np.random.default_rng(1), 100.0, n=2)
    mixed = roads.with_rows(np.array([1, 3]), fresh.kappa)
    expected = Road(
        roads.s, np.stack([roads.kappa[0], fresh.kappa[0], roads.kappa[2], fresh.kappa[1]])
    )
    assert mixed == expected and np.array_equal(mixed.table, expected.table)
    assert roads.row(1) != mixed.row(1)  # the original is untouched


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: roads.curve(radius=2.0), "radius"),
        (lambda: roads.curve(radius=math.nan), "radius"),
        (lambda: roads.curve(clothoid=-1.0), "length"),
        (lambda: RandomRoads(kappa_max=1.0), "kappa_max"),
        (lambda: RandomRoads(cell=0.0), "cell"),
        (lambda: RandomRoads(arc=2.0), "arc"),
        (lambda: RandomRoads().draw(np.random.default_rng(0), 1e7), "cells"),
        (lambda: roads.road_spec("curvy"), "road"),
    ],
)
def test_bad_road_parameters_are_refused(build: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()  # type: ignore[operator]


def test_a_road_the_car_cannot_hold_is_refused() -> None:
    with pytest.raises(ValueError, match="beyond the steering limit"):
        road.check_road(0.05, P, u_max=0.1)  # l kappa = 0.135
    with pytest.raises(ValueError, match=r"too sharp|no longer holds"):
        road.check_road(0.1, P, u_max=1.0)  # R = 10 m: the narrowed lane is narrower than w


def test_a_road_cannot_be_changed_behind_its_tables_back() -> None:
    rd = Road([0.0, 10.0, 40.0], [0.0, 0.01, 0.01])
    for array in (rd.s, rd.kappa, rd.table):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0


def test_replacing_rows_checks_them_as_a_road() -> None:
    batch = Road([0.0, 10.0, 20.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="radius of at least"):
        batch.with_rows(np.array([0]), np.array([[0.0, 1.0, 1.0]]))
    with pytest.raises(ValueError, match="one row per car"):
        batch.with_rows(np.array([0, 1]), np.array([[0.0, 0.01, 0.01]]))
    with pytest.raises(ValueError, match="batch road"):
        Road([0.0, 10.0], [0.0, 0.01]).with_rows(np.array([0]), np.array([[0.0, 0.01]]))
    assert Road([0.0, 1.0, 1.001, 20.0], [0.0, 0.0, 0.01, 0.01]).max_curvature_slope == (
        pytest.approx(10.0)
    )  # a step of exactly the bound: rounding does not refuse it


def test_the_hold_offset_keeps_its_digits_far_along_a_road():
    """On an arc, the offset of a hold of ds is (-kappa ds^2/2, -kappa ds) at any s: taken from
    the segment's own curvature, not as a difference of integrals that grow with s."""
    rd = road.Road(np.array([0.0, 10.0]), np.array([0.0, 0.01]))
    s = np.array([20.0, 1e3, 1e5, 1e6, 3e6])
    dy, dpsi = road.hold_offset(rd, s, 0.1)
    np.testing.assert_allclose(dy, -0.01 * 0.1**2 / 2.0, rtol=1e-12)
    np.testing.assert_allclose(dpsi, -0.01 * 0.1, rtol=1e-12)


@pytest.mark.parametrize("s", [9.95, 4.0, 0.0, 9.999])
def test_the_hold_offset_across_a_breakpoint_is_the_integral(s):
    """Against the definition, -int (K1(u) - K1(s)) du over the hold, by scipy's quadrature."""
    integrate = pytest.importorskip("scipy.integrate")
    rd = road.Road(np.array([0.0, 10.0]), np.array([0.0, 0.01]))
    ds = 0.1

    def rise(u):
        return float(road.heading(rd, u) - road.heading(rd, s))

    dy, dpsi = road.hold_offset(rd, s, ds)
    exact = integrate.quad(rise, s, s + ds, points=[10.0], epsabs=1e-16, epsrel=1e-13)[0]
    assert dy == pytest.approx(-exact, rel=1e-9, abs=1e-16)
    assert dpsi == pytest.approx(-rise(s + ds), rel=1e-12, abs=1e-16)


def test_roads_drawn_each_with_its_generator_are_drawn_as_one_by_one():
    from lanekeep_env.envs.course import Course

    spec = RandomRoads(kappa_max=0.02, kappa_rate_max=2e-3)
    course = Course(spec, P, 0.5, 10.0, None)
    batch = course.draw_each([np.random.default_rng(i) for i in range(5)])
    one_by_one = [course.draw(np.random.default_rng(i)) for i in range(5)]
    assert batch.kappa.shape == (5, len(one_by_one[0].s))
    np.testing.assert_array_equal(batch.kappa, [r.kappa for r in one_by_one])
    np.testing.assert_array_equal(batch.table, np.stack([r.table for r in one_by_one]))
    s, kappa = spec.curvatures(np.random.default_rng(9), 120.0)
    drawn = spec.draw(np.random.default_rng(9), 120.0)
    assert np.array_equal(s, drawn.s) and np.array_equal(kappa, drawn.kappa)
