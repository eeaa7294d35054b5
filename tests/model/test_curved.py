"""The car on curved roads: the Frenet model against a world-frame simulation, the exact corners,
the feedforward transformation, Theorem 2 on continuous-curvature roads, and the env around it."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import lanekeep_env  # noqa: F401  (registers the envs)
from agents.controllers.linear import LinearController
from lanekeep_env import road
from lanekeep_env.core.params import Params
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.model import curved, design
from lanekeep_env.road import geometry
from lanekeep_env.road import named as roads
from lanekeep_env.road.named import RandomRoads
from wrappers import filters
from wrappers import vector as vector_filters

P = Params()


def _scipy() -> tuple:
    """scipy's ODE solver and root finder: the independent reference (the ``test`` extra)."""
    return pytest.importorskip("scipy.integrate"), pytest.importorskip("scipy.optimize")


class WorldRoad:
    """The centre line in the world frame, integrated by a general ODE solver."""

    def __init__(self, rd: road.Road, length: float) -> None:
        integrate, _ = _scipy()

        def tangent(s: float, x: np.ndarray) -> list[float]:
            theta = x[2]
            return [math.cos(theta), math.sin(theta), float(road.curvature(rd, s))]

        self.ode = integrate.solve_ivp(
            tangent,
            (-20.0, length),
            [0.0, 0.0, 0.0],
            dense_output=True,
            rtol=1e-12,
            atol=1e-12,
            max_step=0.5,
        )
        self.shift = self.ode.sol(0.0)  # the frame whose origin is the road at s = 0

    def at(self, s: float) -> np.ndarray:
        return self.ode.sol(s) - self.shift

    def frenet(self, x: float, y: float, yaw: float, s_guess: float) -> tuple[float, float, float]:
        """(s, y_R, psi) of a rear axle at world (x, y) with yaw, by the foot point."""

        def along(s: float) -> float:
            cx, cy, theta = self.at(s)
            return (x - cx) * math.cos(theta) + (y - cy) * math.sin(theta)

        s = _scipy()[1].brentq(along, s_guess - 2.0, s_guess + 2.0, xtol=1e-13)
        cx, cy, theta = self.at(s)
        return s, -(x - cx) * math.sin(theta) + (y - cy) * math.cos(theta), yaw - theta


def _world_episode(rd: road.Road, start: np.ndarray, commands: np.ndarray, dt: float) -> list:
    """The kinematic model (1) with the lag, in the world frame, a command held each period."""
    integrate, _ = _scipy()
    world = WorldRoad(rd, 200.0)
    cx, cy, theta = world.at(0.0)
    y, psi, e = start
    x = [cx - y * math.sin(theta), cy + y * math.cos(theta), theta + psi, e]
    out, s = [], 0.0
    for u in commands:

        def rates(t: float, z: np.ndarray, u: float = float(u)) -> list[float]:
            return [P.V * math.cos(z[2]), P.V * math.sin(z[2]), P.V / P.l * z[3], (u - z[3]) / P.xi]

        x = integrate.solve_ivp(rates, (0.0, dt), x, rtol=1e-12, atol=1e-13).y[:, -1]
        s, y_r, psi_r = world.frenet(x[0], x[1], x[2], s + P.V * dt)
        out.append((s, y_r, psi_r, x[3]))
    return out


@pytest.mark.parametrize(
    "rd", [roads.curve(radius=50.0), roads.s_curve(radius=60.0)], ids=["curve", "s-curve"]
)
def test_the_frenet_kinematic_model_matches_a_world_frame_simulation(rd: road.Road) -> None:
    dt, steps = 0.05, 120  # 6 s: through the clothoids and the arc
    commands = 0.054 + 0.03 * np.sin(np.arange(steps) * 0.3)  # about l/R, wobbling
    start = np.array([0.2, 0.02, 0.0])
    reference = _world_episode(rd, start, commands, dt)
    state, s = tuple(start), 0.0
    for u, (s_ref, y_ref, psi_ref, e_ref) in zip(commands, reference, strict=True):
        state, s = curved.propagate(state, s, float(u), P, dt, "kinematic", rd)
        assert np.allclose([s, *state], [s_ref, y_ref, psi_ref, e_ref], atol=1e-6, rtol=0)


def test_the_small_angle_model_is_propagated_exactly() -> None:
    rd = roads.spiral(radius=40.0)
    start, u, dt = np.array([0.3, -0.02, 0.01]), 0.05, 0.2
    integrate, _ = _scipy()

    def rates(t: float, z: np.ndarray) -> list[float]:
        kappa = float(road.curvature(rd, z[3]))
        return [P.V * z[1], P.V / P.l * (z[2] - P.l * kappa), (u - z[2]) / P.xi, P.V]

    state, s = tuple(start), 8.0
    reference = integrate.solve_ivp(
        rates,
        (0.0, 2.0),
        [*start, s],
        rtol=1e-12,
        atol=1e-13,
        t_eval=np.arange(1, 11) * dt,
        max_step=0.01,
    ).y.T
    for expected in reference:
        state, s = curved.propagate(state, s, u, P, dt, "linear", rd)
        assert np.allclose([*state, s], expected, atol=1e-9, rtol=0)


def test_corner_offsets_are_exact_on_an_arc() -> None:
    radius = 40.0
    arc = road.Road(np.zeros(1), np.array([1.0 / radius]))
    y, psi = 0.4, 0.07
    a = np.array([P.l + P.l_f, P.l + P.l_f, -P.l_r, -P.l_r])
    b = np.array([P.w, -P.w, P.w, -P.w]) / 2
    qx, qy = a * math.cos(psi) - b * math.sin(psi), y + a * math.sin(psi) + b * math.cos(psi)
    circle = radius - np.hypot(qx, radius - qy)  # distance inside the circle of the centre line
    assert np.allclose(curved.corner_offsets(y, psi, 12.0, P, arc), circle, atol=1e-12)


def _world_offsets(rd: road.Road, y: float, psi: float, s: float) -> np.ndarray:
    """Each corner's signed distance from the centre line integrated in the world frame, its
    foot point found by a bracketing root finder: independent of `lanekeep_env.model.curved`."""
    world, (_, optimize) = WorldRoad(rd, s + 20.0), _scipy()
    cx, cy, theta = world.at(s)
    out = []
    for a, b in curved.corners(P):
        ahead, left = (
            a * math.cos(psi) - b * math.sin(psi),
            y + a * math.sin(psi) + b * math.cos(psi),
        )
        qx = cx + ahead * math.cos(theta) - left * math.sin(theta)
        qy = cy + ahead * math.sin(theta) + left * math.cos(theta)

        def along(t: float, qx: float = qx, qy: float = qy) -> float:
            px, py, heading = world.at(t)
            return (qx - px) * math.cos(heading) + (qy - py) * math.sin(heading)

        foot = optimize.brentq(along, s + ahead - 3.0, s + ahead + 3.0, xtol=1e-13)
        px, py, heading = world.at(foot)
        out.append(-(qx - px) * math.sin(heading) + (qy - py) * math.cos(heading))
    return np.array(out)


@pytest.mark.parametrize("s", [-3.0, 4.0, 12.0, 28.0, 45.0, 58.0, 75.0, 120.0])
def test_corner_offsets_match_the_world_frame_on_arcs_clothoids_and_across_them(s: float) -> None:
    """Closed form on the straights and the arc, Newton on the clothoids and across the
    breakpoints: each against the world frame."""
    rd = roads.curve(radius=30.0, lead=10.0, clothoid=20.0, arc=30.0)
    for y, psi in ((0.4, 0.07), (-1.2, -0.2), (1.5, 0.3)):
        got = curved.corner_offsets(y, psi, s, P, rd)
        assert np.allclose(got, _world_offsets(rd, y, psi, s), atol=1e-9, rtol=0), (y, psi)


def test_the_closed_form_holds_on_a_hairpin_far_from_the_line() -> None:
    """On an arc of 5 m a corner 3 m off the line is exact to round-off: the two Newton
    steps that the clothoids take are 4 cm off here (the closed form replaced them on arcs)."""
    radius, rng = 5.0, np.random.default_rng(3)
    arc = road.Road(np.zeros(1), np.array([1.0 / radius]))
    y, psi = rng.uniform(-3.0, 3.0, 5000), rng.uniform(-0.6, 0.6, 5000)
    a = np.array([P.l + P.l_f, P.l + P.l_f, -P.l_r, -P.l_r])
    b = np.array([P.w, -P.w, P.w, -P.w]) / 2
    qx, qy = curved.corner_point(a, b, y[:, None], np.cos(psi)[:, None], np.sin(psi)[:, None])
    near = (qy < radius).all(axis=1)  # on the near side of the centre
    circle = radius - np.hypot(qx, radius - qy)
    got = curved.corner_offsets(y, psi, rng.uniform(-20.0, 20.0, 5000), P, arc)
    assert near.mean() > 0.9
    assert np.allclose(got[near], circle[near], atol=1e-12, rtol=0)


def test_arc_offset_is_the_line_where_the_curvature_vanishes() -> None:
    qx, qy = np.array([3.0, -1.0, 0.5]), np.array([0.7, -1.2, 0.0])
    assert np.array_equal(curved.arc_offset(qx, qy, 0.0), qy)
    tiny = curved.arc_offset(qx, qy, 1e-12)
    assert np.allclose(tiny, qy, atol=1e-11, rtol=0)  # no cancellation as kappa -> 0


def test_on_the_arc_refuses_a_clothoid_the_far_side_and_a_foot_beyond_the_stretch() -> None:
    inside = curved.on_the_arc(4.0, 0.5, 50.0, 0.01, 30.0, 60.0)
    beyond = curved.on_the_arc(4.0, 0.5, 57.0, 0.01, 30.0, 60.0)  # its foot past 60 m
    far_side = curved.on_the_arc(0.5, 6.0, 50.0, 0.2, 30.0, 60.0)  # beyond the centre, 5 m
    clothoid = curved.on_the_arc(0.0, 0.0, 50.0, 0.01, math.inf, -math.inf)
    assert inside and not beyond and not far_side and not clothoid


def test_on_a_straight_road_the_curved_functions_are_the_straight_ones() -> None:
    flat = road.Road(np.array([0.0, 50.0]), np.zeros(2))
    state = (0.3, 0.04, 0.02)
    from lanekeep_env.model import dynamics, lane

    assert curved.road_margin(state, 7.0, P, flat) == pytest.approx(lane.lane_margin(state, P))
    after, _ = curved.propagate(state, 7.0, 0.1, P, 0.01, "linear", flat)
    assert np.allclose(after, dynamics.step(np.array(state), 0.1, P, 0.01), atol=1e-15)


def _curve_against_straight(dt: float, feedforward: str) -> float:
    """The largest gap between (y_R, psi, e - l kappa) on a clothoid under the continuous LCCBF
    and (y_R, psi, e) on the straight road under the same filter fed ``v = u_d - l kappa - xi l
    dkappa/dt``, over 2 s."""
    rd = road.Road(np.array([0.0, 30.0]), np.array([0.0, 1.0 / 60.0]))  # a clothoid from s = 0
    env = filters.LCCBFFilter(
        LaneKeepLagEnv(road=rd, dt=dt), sampled=False, feedforward=feedforward
    )
    straight = design.design_filter(
        "lccbf", P, dt, env.car.u_max, sampled=False, road_curvature=rd.max_curvature
    )  # the same narrowed lane
    start = np.array([0.2, 0.06, 0.02])
    env.reset(options={"state": start})
    state, gap, u_d = tuple(start), 0.0, 0.08  # the filter is active for part of the way
    for _ in range(round(2.0 / dt)):
        s = env.car.s
        ahead = P.l * road.curvature(rd, s) + P.xi * P.l * P.V * road.curvature_slope(rd, s)
        env.step(np.array([u_d], dtype=np.float32))
        _, out = straight.apply(state, float(np.float32(u_d)) - ahead)
        state, _ = curved.propagate(state, 0.0, out.u, P, dt, "linear", roads.straight())
        y, psi, e = env.car.state
        eps = e - P.l * road.curvature(rd, env.car.s)
        gap = max(gap, *np.abs([y - state[0], psi - state[1], eps - state[2]]))
    return gap


def test_the_feedforward_turns_the_curve_into_the_straight_road() -> None:
    """Exact in continuous time: under the hold the curvature moves within a period, so the gap
    is first order in dt and vanishes with it. Without the xi term it does not."""
    coarse, fine = _curve_against_straight(4e-3, "full"), _curve_against_straight(4e-4, "full")
    assert fine < 3e-5 and fine < coarse / 7, (coarse, fine)  # 1.3e-4 and 1.3e-5 here
    assert _curve_against_straight(4e-3, "curvature") > 100 * coarse


COMMANDS = st.sampled_from(["random", "left", "right", "bangbang"])


@settings(max_examples=12, deadline=None)
@example(kappa_max=0.007, rate=0.0029413586824266745, dt=0.05, command="right", seed=1775)
@given(
    kappa_max=st.floats(0.002, 0.03),
    rate=st.floats(1e-4, 3e-3),
    dt=st.sampled_from([0.01, 0.05]),
    command=COMMANDS,
    seed=st.integers(0, 2**16),
)
def test_lccbf_keeps_every_corner_in_on_continuous_curvature_roads(
    kappa_max: float, rate: float, dt: float, command: str, seed: int
) -> None:
    """Theorem 2 on curves: from S_lc ∩ S~, sampled LCCBF with the full feedforward keeps every
    corner in the curved lane, whatever the nominal command, and h >= 0 at every update up to
    its model's error. The filter predicts the small-angle Frenet model, which drops
    ``1/(1 - kappa y_R)``; the env drives the exact curve. The explicit example is the worst
    found (h = -2.4e-6 there, every corner 0.155 m in); 40 other random draws kept h >= 0."""
    n = 16
    spec = RandomRoads(kappa_max=kappa_max, kappa_rate_max=rate, cell=5.0)
    env = vector_filters.LCCBFFilter(
        LaneKeepLagVectorEnv(
            n,
            autoreset_mode="Disabled",
            road=spec,
            init_set="lccbf",
            dt=dt,
            time_limit=4.0,
            terminate_on_violation=False,
        ),
        compiled=False,
    )
    env.reset(seed=seed)
    rng, u_max = np.random.default_rng(seed), env.unwrapped.u_max
    for k in range(round(4.0 / dt)):
        u = {
            "random": rng.uniform(-u_max, u_max, n),
            "left": np.full(n, u_max),
            "right": np.full(n, -u_max),
            "bangbang": np.full(n, u_max if (k * dt) % 1.0 < 0.5 else -u_max),
        }[command]
        with warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # never singular
            _, _, _, _, info = env.step(u[:, None])
        assert np.all(info["margin"] >= 0.0), (k, info["margin"].min())
        assert np.all(info["h"] >= -1e-5), (k, info["h"].min())


def test_the_vector_env_and_filter_equal_a_loop_of_single_ones_on_random_roads() -> None:
    n, kw = (
        3,
        {"road": "random", "init_set": "lccbf", "curvature_preview": (10.0,), "model": "kinematic"},
    )
    venv = vector_filters.LCCBFFilter(
        LaneKeepLagVectorEnv(n, autoreset_mode="Disabled", **kw), sampled=False, compiled=False
    )
    singles = [filters.LCCBFFilter(LaneKeepLagEnv(**kw), sampled=False) for _ in range(n)]
    obs, _ = venv.reset(seed=5)
    assert np.array_equal(obs, [e.reset(seed=5 + i)[0] for i, e in enumerate(singles)])
    rng = np.random.default_rng(0)
    for _ in range(150):
        actions = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs, _, _, _, info = venv.step(actions)
        outs = [e.step(actions[i]) for i, e in enumerate(singles)]
        assert np.allclose(obs, [o[0] for o in outs], atol=1e-6, rtol=0)
        for key in ("margin", "u_filtered", "s", "curvature"):
            assert np.allclose(info[key], [o[4][key] for o in outs], atol=1e-12, rtol=0), key


def test_random_roads_are_drawn_from_the_env_seed() -> None:
    env = LaneKeepLagEnv(road="random")
    env.reset(seed=3)
    first = env.road
    env.reset(seed=3)
    assert env.road == first
    env.reset(seed=4)
    assert env.road != first


def test_the_road_env_observes_the_curvature_ahead_and_passes_the_checker() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("LaneKeepLagRoad-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (8,) and env.observation_space.contains(obs)
    car = env.unwrapped
    assert obs[3] == pytest.approx(road.curvature(car.road, 0.0))
    assert obs[7] == pytest.approx(road.curvature(car.road, 40.0), abs=1e-8)
    assert {"s", "curvature"} <= set(info)
    check_env(env.unwrapped, skip_render_check=True)
    assert gym.make("LaneKeepLag-v0").observation_space.shape == (3,)  # unchanged


def test_the_linear_controller_holds_an_arc_with_its_feedforward() -> None:
    arc = road.Road(np.zeros(1), np.array([0.01]))
    env = LaneKeepLagEnv(road=arc, curvature_preview=())
    obs, _ = env.reset(options={"state": [0.0, 0.0, P.l * 0.01]})
    policy = LinearController(observes_road=True)
    for _ in range(500):
        obs, *_ = env.step(policy.predict(obs)[0])
    assert np.allclose(env.state, [0.0, 0.0, P.l * 0.01], atol=1e-6)
    assert LinearController().predict(np.zeros(3))[0] == 0.0  # (4) without a road
    with pytest.raises(ValueError, match="columns 3 and 4"):
        policy.predict(np.zeros(3))


def test_the_linear_controller_reads_a_track_reference_as_no_road() -> None:
    """A track task's observation has five columns too: only observes_road reads the road."""
    track_obs = np.array([0.1, 0.0, 0.0, 1.0, 1.0])
    assert LinearController()(track_obs) == pytest.approx(-Params.P_y * 0.1)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"road": "curved"}, ValueError, "road"),
        ({"road": 3}, TypeError, "road"),
        ({"road": roads.curve(radius=50.0), "delta_max": 0.04}, ValueError, "steering limit"),
        ({"road": RandomRoads(kappa_rate_max=0.5), "delta_max": 0.5}, ValueError, "xi l V"),
        ({"road": roads.curve(radius=9.0)}, ValueError, r"too sharp|no longer holds"),
        ({"road": "curve", "curvature_preview": "far"}, TypeError, "curvature_preview"),
        ({"road": "curve", "curvature_preview": (-1.0,)}, ValueError, "curvature_preview"),
        ({"road": "curve", "curvature_preview": (math.nan,)}, ValueError, "curvature_preview"),
    ],
)
def test_bad_road_arguments_are_refused_by_name(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        LaneKeepLagEnv(**kwargs)


def test_a_preview_is_any_flat_sequence_and_an_empty_one_observes_the_curvature_alone() -> None:
    env = LaneKeepLagEnv(road="curve", curvature_preview=np.array([5.0, 10.0]))
    assert env.observation_space.shape == (7,)
    assert LaneKeepLagEnv(road="curve", curvature_preview=()).reset(seed=0)[0].shape == (5,)
    with pytest.raises(TypeError, match="curvature_preview"):
        LaneKeepLagEnv(road="curve", curvature_preview=[[5.0]])


def test_a_bad_feedforward_is_refused() -> None:
    with pytest.raises(ValueError, match="feedforward"):
        filters.LCCBFFilter(LaneKeepLagEnv(road="curve"), feedforward="ful")


def test_the_straight_env_is_unchanged_by_the_road_machinery() -> None:
    env = LaneKeepLagEnv()
    obs, info = env.reset(seed=0)
    assert obs.shape == (3,) and "s" not in info and not env.course.curved


def test_a_vector_reset_checks_each_reset_state_at_its_own_place_on_the_road() -> None:
    """A bad state of a car being reset is refused even when another car's row, not reset and
    mid-curve, fails the test first."""
    env = LaneKeepLagVectorEnv(2, autoreset_mode="Disabled", road="curve")
    env.reset(seed=0, options={"state": [0.0, 0.0, 0.0]})
    env.s[:] = 40.0  # both cars on the arc
    mask = np.array([False, True])
    with pytest.raises(ValueError, match="finite"):
        env.reset(options={"reset_mask": mask, "state": [[-0.787, 0.0, 0.0], [5.0, 0.0, np.nan]]})
    with pytest.raises(ValueError, match="of env 1: the car's box is"):
        env.reset(options={"reset_mask": mask, "state": [[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]]})
    env.reset(options={"reset_mask": mask, "state": [[9.0, 0.0, 0.0], [0.1, 0.0, 0.0]]})
    assert env.state[1].tolist() == [0.1, 0.0, 0.0] and env.s[1] == 0.0  # row 0 is not used


def test_the_centre_line_series_is_exact_across_breakpoints():
    """Against scipy's adaptive quadrature of the closed-form tangent angle, told where the
    breakpoints are, and the tangent against the angle's cosine and sine: the series chained
    piece by piece is exact to rounding, across breakpoints and on a 5 m hairpin's curvature."""
    integrate = pytest.importorskip("scipy.integrate")
    rd = road.Road(
        np.array([0.0, 10.0, 10.5, 11.0, 30.0, 32.0]), np.array([0.0, 0.05, -0.05, 0.2, 0.2, 0.0])
    )
    rng = np.random.default_rng(0)
    s, sigma = rng.uniform(5.0, 34.0, 200), rng.uniform(-5.0, 5.0, 200)
    base = road.heading_of(rd.s, rd.table, s)
    x, y, cos_phi, sin_phi = geometry.centre_line(rd.s, rd.table, s, sigma)
    phi = road.heading_of(rd.s, rd.table, s + sigma) - base
    assert np.allclose(cos_phi, np.cos(phi), atol=1e-14, rtol=0)
    assert np.allclose(sin_phi, np.sin(phi), atol=1e-14, rtol=0)
    spans = 0
    for i in range(len(s)):
        low, high = sorted((s[i], s[i] + sigma[i]))
        cuts = sorted(b for b in rd.s if low < b < high)
        spans += bool(cuts)

        def angle(t, i=i):
            return float(road.heading_of(rd.s, rd.table, t)) - base[i]

        for value, f in ((x[i], np.cos), (y[i], np.sin)):
            exact = integrate.quad(
                lambda t, f=f: f(angle(t)),
                s[i],
                s[i] + sigma[i],
                points=cuts or None,
                epsabs=1e-15,
                epsrel=1e-15,
                limit=200,
            )[0]
            assert value == pytest.approx(exact, abs=1e-13)
    assert spans > 25  # many intervals cross a breakpoint: the case in question


def test_the_centre_line_series_is_exact_to_20_m_on_the_sharpest_arc():
    """Where `curved.FOOT_REACH` keeps Newton: the arc of radius 5 m in closed form."""
    arc = road.Road(np.array([0.0, 1.0]), np.array([0.2, 0.2]))
    sigma = np.linspace(-20.0, 20.0, 401)
    x, y, cos_phi, sin_phi = geometry.centre_line(arc.s, arc.table, np.full(401, 2.0), sigma)
    angle = 0.2 * sigma
    assert np.allclose(x, np.sin(angle) / 0.2, atol=1e-13, rtol=0)
    assert np.allclose(y, (1.0 - np.cos(angle)) / 0.2, atol=1e-13, rtol=0)
    assert np.allclose(cos_phi, np.cos(angle), atol=1e-14, rtol=0)
    assert np.allclose(sin_phi, np.sin(angle), atol=1e-14, rtol=0)


def test_a_corner_near_the_centre_of_curvature_gets_a_finite_margin():
    """Found by review: Newton's step divided by about 0 there and sent its iterate thousands
    of metres along, where the series is not exact (1e241 m, and nan). Now the step and the
    iterate are bounded: finite numbers, the same on both paths."""
    rd = road.Road(np.array([0.0, 20.0, 20.02, 60.0]), np.array([0.0, 0.0, 0.2, 0.2]))
    s_c, n_c = curved.foot_point(0.01, 5.0, 30.0, rd.s, rd.table)
    assert abs(s_c - 30.0) <= curved.FOOT_REACH and abs(n_c) < 10.0
    out = road.Road(np.array([0.0, 20.0, 40.0, 80.0]), np.array([0.0, 0.0, 0.2, 0.2]))
    y, psi = np.meshgrid(np.linspace(-2.0, 8.0, 41), np.linspace(-1.5, 1.5, 25))
    states = np.stack([y.ravel(), psi.ravel(), np.zeros(y.size)], axis=1)
    margins = curved.road_margin(states, np.full(y.size, 35.0), P, out)
    assert np.isfinite(margins).all()


def test_the_compiled_centre_line_is_the_numpy_one_across_breakpoints():
    pytest.importorskip("numba")
    import numba

    from lanekeep_env import compiled  # noqa: F401  (registers the compiled twins)

    @numba.njit
    def one(grid, table, s, sigma):
        return geometry.centre_line(grid, table, s, sigma)

    rd = road.Road(np.array([0.0, 2.0, 2.02, 5.0]), np.array([0.0, 0.1, -0.1, -0.1]))
    s, sigma = (
        np.array([1.0, 3.0, 2.01, 4.0, 1.5, -3.0]),
        np.array([2.5, -2.0, 0.0, -3.5, 0.3, 4.0]),
    )
    numpys = geometry.centre_line(rd.s, rd.table, s, sigma)
    for i in range(len(s)):
        got = one(rd.s, rd.table, s[i], sigma[i])
        assert got == pytest.approx([v[i] for v in numpys], abs=1e-15)
        assert got == geometry.centre_line_of(rd.s, rd.table, s[i], sigma[i])  # the same floats
