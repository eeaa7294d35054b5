"""The lane CBF of the lag-free tyre model (`lanekeep_env.model.tyre_lane`): its Riccati
solution, validity as a CBF within the steering limit, the corners in the lane (exact
geometry), a level that is as large as its bounds allow, and the cars and designs it refuses."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, tyre_lane, vehicle
from lanekeep_env.model.linear import LinearPlant
from lanekeep_env.model.vehicle import TYRES, Tyres

U_MAX = 1.0
SPEEDS = (5.0, 10.0, 20.0, 30.0)
OTHER_CAR = {"l": 3.5, "l_f": 1.0, "l_r": 1.2, "w": 2.2, "y_max": 1.6}
"""A longer, wider car than Table I's, in a lane of its own; it oversteers a little on Tyres()
(``a C_f > b C_r``) but its critical speed (43 m/s wet) lies well above 30 m/s."""
CARS = {
    "table-i": {},
    "narrow-lane": {"y_max": 1.2},
    "other-car": OTHER_CAR,
}


def weights() -> np.ndarray:
    return np.diag(tyre_lane.LANE_WEIGHTS)


def design(p: Params, tyres: Tyres, u_max: float = U_MAX):
    """``(plant, cbf, X)`` of the lane CBF ``d - x^T X x`` of the car."""
    plant = tyre_lane.chassis_plant(p, tyres)
    cbf = tyre_lane.tyre_lane_cbf(p, tyres, u_max)
    return plant, cbf, -cbf.barrier.Q


def on_boundary(X: np.ndarray, d: float, direction: np.ndarray) -> np.ndarray:
    """The point of ``x^T X x = d`` along ``direction`` (nonzero) from the origin."""
    return direction * math.sqrt(d / float(direction @ X @ direction))


def worst_point(X: np.ndarray, d: float, c: np.ndarray) -> np.ndarray:
    """Where ``c^T x`` is largest on ``x^T X x <= d``: ``sqrt(d) X^-1 c / sqrt(c^T X^-1 c)``."""
    towards = np.linalg.solve(X, c)
    return towards * math.sqrt(d / float(c @ towards))


# The Riccati solution ----------------------------------------------------------------------


@pytest.mark.parametrize("V", SPEEDS)
@pytest.mark.parametrize("tyres", sorted(TYRES))
def test_riccati_is_scipys_stabilising_solution(V, tyres):
    linalg = pytest.importorskip("scipy.linalg")
    plant = tyre_lane.chassis_plant(Params(V=V), TYRES[tyres])
    A, B, W, rho = plant.A, plant.B, weights(), tyre_lane.STEER_WEIGHT
    X = tyre_lane.riccati(A, B, W, rho)
    theirs = linalg.solve_continuous_are(A, B[:, None], W, np.array([[rho]]))
    np.testing.assert_allclose(X, theirs, rtol=1e-8, atol=1e-10 * np.abs(theirs).max())
    residual = A.T @ X + X @ A - np.outer(X @ B, X @ B) / rho + W
    scale = np.abs(A.T @ X).max() + np.abs(np.outer(X @ B, X @ B)).max() / rho + 1.0
    assert np.abs(residual).max() <= 1e-9 * scale
    assert np.array_equal(X, X.T) and np.linalg.eigvalsh(X).min() > 0.0  # positive definite
    K = B @ X / rho
    assert np.linalg.eigvals(A - np.outer(B, K)).real.max() < 0.0  # stabilising


def test_riccati_refuses_a_cost_that_leaves_a_mode_on_the_imaginary_axis():
    # W = 0 and no input: the Hamiltonian is 0, with no stable subspace at all
    with pytest.raises(ValueError, match="no stabilising solution"):
        tyre_lane.riccati(np.zeros((1, 1)), np.zeros(1), np.zeros((1, 1)), 1.0)


def test_riccati_refuses_a_plant_it_cannot_stabilise():
    A = np.diag([1.0, -1.0])  # the unstable mode gets no input
    with pytest.raises(ValueError, match="no stabilising solution"):
        tyre_lane.riccati(A, np.array([0.0, 1.0]), np.eye(2), 1.0)


# Validity: a CBF whose feedback is admissible everywhere on its set ------------------------

cars = st.tuples(st.floats(5.0, 30.0), st.sampled_from(sorted(TYRES)))
unit_vectors = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 1e-3
)


@settings(max_examples=150, deadline=None)
@given(cars, unit_vectors, st.floats(0.0, 1.0))
def test_the_feedback_is_admissible_and_keeps_h_from_falling_inside_the_set(car, v, radius):
    V, tyres = car
    p = Params(V=V)
    plant, cbf, X = design(p, TYRES[tyres])
    x = radius * on_boundary(X, cbf.level, np.asarray(v))
    h = float(cbf.barrier.value(x))
    assert h >= -1e-12 * cbf.level
    u = -float(cbf.gain @ x)
    assert abs(u) <= U_MAX + 1e-9
    flow = plant.A @ x + plant.B * u
    rate = float(cbf.barrier.gradient(x) @ flow)
    assert rate >= -1e-12 * cbf.level  # d(x^T X x)/dt = -x^T (W + rho K^T K) x <= 0
    assert rate + p.gamma * h >= -1e-12 * cbf.level
    W, rho = weights(), tyre_lane.STEER_WEIGHT
    expected = float(x @ W @ x) + rho * u * u  # the Riccati equation, along e = -K x
    assert rate == pytest.approx(expected, rel=1e-7, abs=1e-12)


@settings(max_examples=150, deadline=None)
@given(cars, unit_vectors, st.floats(0.05, 1.0))
def test_the_drift_alone_keeps_h_from_falling_where_the_input_has_no_grip(car, v, radius):
    V, tyres = car
    plant, cbf, X = design(Params(V=V), TYRES[tyres])
    normal = X @ plant.B  # L_g h = -2 x^T X B vanishes on the plane normal to it
    v = np.asarray(v)
    in_plane = v - (v @ normal) / (normal @ normal) * normal
    if np.linalg.norm(in_plane) < 1e-3:
        in_plane = np.linalg.svd(normal[None, :])[2][1]  # another direction of the plane
    x = radius * on_boundary(X, cbf.level, in_plane)
    lie_g = float(cbf.barrier.gradient(x) @ plant.B)
    assert abs(lie_g) <= 1e-9 * np.linalg.norm(cbf.barrier.gradient(x)) * np.linalg.norm(plant.B)
    lie_f = float(cbf.barrier.gradient(x) @ plant.A @ x)
    assert lie_f >= -1e-12 * cbf.level
    assert lie_f == pytest.approx(float(x @ weights() @ x), rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("tyres", sorted(TYRES))
def test_the_lie_derivatives_are_the_rate_of_h_along_the_exact_flow(tyres):
    from lanekeep_env.core.linalg import expm

    rng = np.random.default_rng(4)
    for V in SPEEDS:
        plant, cbf, X = design(Params(V=V), TYRES[tyres])
        for _ in range(10):
            x = rng.uniform(0.0, 1.0) * on_boundary(X, cbf.level, rng.normal(size=4))
            u = float(rng.uniform(-U_MAX, U_MAX))
            gradient = cbf.barrier.gradient(x)
            lie_f, lie_g = float(gradient @ plant.A @ x), float(gradient @ plant.B)
            # the exact trajectory of dx/dt = A x + B u from x, u held: [x; 1] under [[A, Bu]; 0]
            augmented = np.zeros((5, 5))
            augmented[:4, :4], augmented[:4, 4] = plant.A, plant.B * u
            step = 1e-5

            def h_at(t, x=x, augmented=augmented, h=cbf.barrier):
                return float(h.value((expm(augmented * t) @ np.append(x, 1.0))[:4]))

            numeric = (h_at(step) - h_at(-step)) / (2 * step)
            assert numeric == pytest.approx(lie_f + lie_g * u, rel=1e-5, abs=1e-9)


# Every corner in the lane, exact geometry --------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(cars, st.sampled_from(sorted(CARS)), unit_vectors)
def test_every_corner_of_the_boundary_lies_in_the_lane(car, which, v):
    V, tyres = car
    p = Params(V=V, **CARS[which])
    _, cbf, X = design(p, TYRES[tyres])
    x = on_boundary(X, cbf.level, np.asarray(v))
    assert float(cbf.barrier.value(x)) == pytest.approx(0.0, abs=1e-12)
    assert lane.lane_margin((x[0], x[1], 0.0), p) >= 0.0


def test_the_inside_of_the_set_keeps_its_corners_in_too():
    rng = np.random.default_rng(1)
    for which, car in CARS.items():
        for tyres in sorted(TYRES):
            p = Params(V=20.0, **car)
            _, cbf, X = design(p, TYRES[tyres])
            directions = rng.normal(size=(500, 4))
            points = np.array([on_boundary(X, cbf.level, d) for d in directions])
            points *= rng.uniform(0.0, 1.0, (500, 1))
            states = np.column_stack([points[:, :2], np.zeros(500)])
            assert np.min(lane.lane_margin(states, p)) >= 0.0, which


# The level is as large as its bounds allow -------------------------------------------------


def corner_directions(p: Params) -> list[tuple[float, np.ndarray]]:
    return [(reach, np.array([1.0, reach, 0.0, 0.0])) for reach in (p.l + p.l_f, -p.l_r)]


def bound_slacks(p: Params, cbf, X: np.ndarray, level: float, u_max: float) -> dict[str, float]:
    """Each bound's room left at ``level`` (the bounds of `tyre_lane.level`), >= 0 when met."""
    inverse = np.linalg.inv(X)
    psi_bar = math.sqrt(level * inverse[1, 1])
    slack = {"steering": u_max - math.sqrt(level * float(cbf.gain @ inverse @ cbf.gain))}
    for reach, c in corner_directions(p):
        reach_of = math.sqrt(level * float(c @ inverse @ c))  # max |y_R + s psi| on the set
        room = p.y_max - p.w / 2.0 - abs(reach) * psi_bar**3 / 6.0
        slack[f"corner {reach:+.2f}"] = room - reach_of
    return slack


@pytest.mark.parametrize("V", SPEEDS)
@pytest.mark.parametrize("tyres", sorted(TYRES))
@pytest.mark.parametrize("which", sorted(CARS))
@pytest.mark.parametrize("u_max", [U_MAX, 0.1])
def test_the_level_is_where_the_binding_bound_becomes_active(V, tyres, which, u_max):
    p = Params(V=V, **CARS[which])
    _, cbf, X = design(p, TYRES[tyres], u_max)
    at_level = bound_slacks(p, cbf, X, cbf.level, u_max)
    assert min(at_level.values()) >= -1e-9  # every bound met
    assert min(at_level.values()) <= 1e-6  # and one active: d is no smaller than it must be
    beyond = bound_slacks(p, cbf, X, 1.01 * cbf.level, u_max)
    assert min(beyond.values()) < 0.0  # 1% more breaks the binding bound
    binding = min(at_level, key=at_level.__getitem__)
    if binding == "steering":  # the feedback reaches the limit at the worst point of the set
        x = worst_point(X, cbf.level, cbf.gain)
        assert abs(float(cbf.gain @ x)) == pytest.approx(u_max, abs=1e-6)
    else:  # a corner reaches its bound there, and the exact margin is within the bound's slack
        reach = float(binding.split()[1])
        x = worst_point(X, cbf.level, np.array([1.0, reach, 0.0, 0.0]))
        psi_bar = math.sqrt(cbf.level * np.linalg.inv(X)[1, 1])
        assert x[0] + reach * x[1] == pytest.approx(
            p.y_max - p.w / 2 - abs(reach) * psi_bar**3 / 6, abs=1e-6
        )
        slack = p.w / 2 * (1 - math.cos(psi_bar)) + abs(reach) * psi_bar**3 / 6
        margin = float(lane.lane_margin((x[0], x[1], 0.0), p))
        assert 0.0 <= margin <= slack + 1e-9


def test_a_small_steering_limit_binds_and_a_large_one_leaves_the_corners_binding():
    p, tyres = Params(V=20.0), TYRES["dry"]
    for u_max, binding in ((0.1, "steering"), (U_MAX, "corner")):
        _, cbf, X = design(p, tyres, u_max)
        slack = bound_slacks(p, cbf, X, cbf.level, u_max)
        assert min(slack, key=slack.__getitem__).startswith(binding)


# Bad input ---------------------------------------------------------------------------------


def oversteering() -> tuple[Tyres, float]:
    """A car with its centre of gravity near the rear axle (``a C_f > b C_r``), and its
    critical speed."""
    tyres = Tyres(cg_to_rear=0.8)
    limit = vehicle.critical_speed(Params(), tyres)
    assert math.isfinite(limit) and 5.0 < limit < 40.0
    return tyres, limit


def test_a_lag_free_car_is_refused():
    for make in (
        lambda: tyre_lane.chassis_plant(Params(xi=0.0), TYRES["dry"]),
        lambda: tyre_lane.tyre_model_filter("lccbf", Params(xi=0.0), TYRES["dry"], 1.0, None),
        lambda: tyre_lane.tyre_model_filter("bscbf", Params(xi=0.0), TYRES["wet"], 1.0, 0.01),
    ):
        with pytest.raises(ValueError, match=r"xi=0\.0: must be > 0"):
            make()


def test_an_oversteering_car_near_its_critical_speed_is_refused():
    tyres, limit = oversteering()
    below = vehicle.CRITICAL_SHARE * limit * 0.99
    plant = tyre_lane.chassis_plant(Params(V=below), tyres)  # served below the share
    assert isinstance(plant, LinearPlant)
    for V in (vehicle.CRITICAL_SHARE * limit * 1.001, 0.99 * limit):
        with pytest.raises(ValueError, match=rf"V={V}: this car oversteers.*critical speed"):
            tyre_lane.chassis_plant(Params(V=V), tyres)
        with pytest.raises(ValueError, match=rf"V={V}: this car oversteers"):
            tyre_lane.tyre_model_filter("lccbf", Params(V=V), tyres, 1.0, 0.01)


def test_an_unknown_barrier_is_refused_by_the_filter_builder():
    with pytest.raises(ValueError, match=r"barrier='hocbf': the tyre model has \('lccbf'"):
        tyre_lane.tyre_model_filter("hocbf", Params(), TYRES["dry"], 1.0, None)


@pytest.mark.parametrize(
    ("barrier", "overrides", "curvature", "message"),
    [
        ("hocbf", {}, 0.0, r"who: the tyre model has the filters .*; hocbf is designed on"),
        ("cbf", {}, 0.0, r"who: the tyre model has the filters .*; cbf is designed on"),
        ("lccbf", {}, 0.01, "who: the tyre-model filter is built for the straight road"),
        ("bscbf", {}, 0.02, "straight road; on a curved road use model='linear'"),
        ("bscbf", {"k_y": 1.0}, 0.0, "who: k_y: the tyre-model BSCBF's virtual controller"),
        ("bscbf", {"k_psi": 1.0, "k_y": 1.0}, 0.0, "who: k_psi, k_y: the tyre-model BSCBF"),
    ],
)
def test_check_tyre_design_names_what_the_tyre_model_does_not_take(
    barrier, overrides, curvature, message
):
    with pytest.raises(ValueError, match=message):
        tyre_lane.check_tyre_design("who", barrier, overrides, curvature)
    tyre_lane.check_tyre_design("who", "lccbf", {"gamma": 2.0}, 0.0)  # what it does take
    tyre_lane.check_tyre_design("who", "bscbf", {"mu": 0.5}, 0.0)
