"""The plant options against independent integrations: the dynamic model, the rate limit, the
disturbance; the kinematic limit of stiff tyres; seeded determinism, single and vector."""

import math

import numpy as np
import pytest

from lanekeep_env.core.params import Params
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.model import vehicle
from lanekeep_env.model.vehicle import Tyres

COMMANDS = np.random.default_rng(5).uniform(-0.15, 0.15, size=300)
START = [0.2, 0.02, 0.05]


def _solve_ivp():
    return pytest.importorskip("scipy.integrate").solve_ivp


def bicycle(t, z, u, p, tyres, d, rate=None):
    """The single-track model written from its forces, not from vehicle.continuous_model."""
    _, psi, e, v, r = z
    b = tyres.cg_to_rear
    a = p.l - b
    force_front = tyres.C_f * (e - (v + a * r) / p.V)  # F = C alpha
    force_rear = tyres.C_r * (-(v - b * r) / p.V)
    e_rate = (u - e) / p.xi
    if rate is not None:
        e_rate = np.clip(e_rate, -rate * (1 + e * e), rate * (1 + e * e))
    return [
        p.V * psi + v - b * r + d[0],
        r + d[1],
        e_rate,
        (force_front + force_rear) / tyres.mass - p.V * r,
        (a * force_front - b * force_rear) / tyres.yaw_inertia,
    ]


def reference(p, tyres, dt, commands, d=(0.0, 0.0), rate=None):
    """The ODE solver's trajectory under the zero-order hold, from the env's start."""
    solve_ivp = _solve_ivp()
    v0, r0 = vehicle.steady_chassis(START[2], p, tyres)
    z = np.array([*START, v0, r0])
    out = []
    for u in commands:
        sol = solve_ivp(
            bicycle,
            (0.0, dt),
            z,
            args=(u, p, tyres, d, rate),
            method="DOP853",
            rtol=1e-12,
            atol=1e-13,
            max_step=dt / 8,
        )
        z = sol.y[:, -1]
        out.append(z.copy())
    return np.array(out)


def trajectory(commands, **kwargs):
    env = LaneKeepLagEnv(model="dynamic", terminate_on_violation=False, **kwargs)
    env.reset(options={"state": START})
    rows = []
    for u in commands:
        _, _, _, _, info = env.step(np.array([u]))
        rows.append([*env.state, info["lateral_velocity"], info["yaw_rate"]])
    return np.array(rows)


@pytest.mark.parametrize("V", [5.0, 10.0, 30.0])
@pytest.mark.parametrize("tyres", ["dry", "wet"])
def test_dynamic_model_matches_an_ode_solver(V, tyres):
    p = Params(V=V)
    got = trajectory(COMMANDS, V=V, tyres=tyres)
    expected = reference(p, vehicle.TYRES[tyres], 0.01, COMMANDS)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)


def test_disturbance_on_each_channel_matches_an_ode_solver():
    p, tyres = Params(), vehicle.TYRES["dry"]
    for channel, d in (("lateral_velocity", (0.3, 0.0)), ("yaw_rate", (0.0, 0.05))):
        disturbance = {"amplitude": max(d), "channel": channel}
        got = trajectory(COMMANDS[:100], disturbance=disturbance)
        expected = reference(p, tyres, 0.01, COMMANDS[:100], d=d)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)


def test_rate_limit_matches_an_ode_solver_and_binds():
    p, tyres = Params(), vehicle.TYRES["dry"]
    commands = np.repeat([0.6, -0.6, 0.2], 40)  # steps far beyond what 0.5 rad/s can follow
    got = trajectory(commands, steer_rate_max=0.5)
    expected = reference(p, tyres, 0.01, commands, rate=0.5)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)
    steering = np.arctan(np.concatenate([[START[2]], got[:, 2]]))
    assert np.max(np.abs(np.diff(steering))) <= 0.5 * 0.01 * (1 + 1e-9)
    assert np.max(np.abs(np.diff(steering))) > 0.49 * 0.01  # and it does bind


def test_a_substep_at_the_limit_turns_the_wheels_by_exactly_rate_h():
    """The addition formula against the tangent of the turned angle, both ways and at the
    steering limit: within a few units in the last place."""
    from lanekeep_env.plant import motion, plant_of

    p = Params()
    plant = plant_of("linear", None, 0.5, 0.2, None, {}, p)
    fm = motion.as_floats(motion.flat_motion(motion.motion(plant, p, None, 0.01), 0.01))
    for e in np.linspace(-1.0, 1.0, 41).tolist():
        for u in (e + 5.0, e - 5.0):  # far beyond the limit: the ramp is taken
            after = motion.substep(fm, (0.0, 0.0, e), u, 0.0)[2]
            turned = math.tan(math.atan(e) + math.copysign(0.5 * fm.h, u - e))
            assert after == pytest.approx(turned, rel=4e-16, abs=1e-17)


def test_a_limit_that_never_binds_is_no_limit():
    free = trajectory(COMMANDS[:100])
    loose = trajectory(COMMANDS[:100], steer_rate_max=100.0)  # never binds: the exact step
    np.testing.assert_allclose(loose, free, rtol=0, atol=1e-9)


def test_stiff_tyres_tend_to_the_kinematic_model_3():
    linear = LaneKeepLagEnv(terminate_on_violation=False)
    linear.reset(options={"state": START})
    kinematic = np.array([linear.step(np.array([u])) and linear.state for u in COMMANDS])
    gaps = []
    for stiffness in (1e7, 1e9, 1e11):
        tyres = Tyres(C_f=stiffness, C_r=stiffness)
        gaps.append(np.max(np.abs(trajectory(COMMANDS, tyres=tyres)[:, :3] - kinematic)))
    assert 50 < gaps[0] / gaps[1] < 200 and 50 < gaps[1] / gaps[2] < 200  # it shrinks as 1/C
    assert gaps[2] < 1e-6


def test_steady_chassis_is_the_kinematic_one_for_stiff_tyres_and_solves_the_model():
    p, e = Params(), 0.1
    v, r = vehicle.steady_chassis(e, p, Tyres(C_f=1e12, C_r=1e12))
    assert r == pytest.approx(p.V * e / p.l, rel=1e-6)
    assert v == pytest.approx(Tyres().cg_to_rear * p.V * e / p.l, rel=1e-6)
    tyres = vehicle.TYRES["wet"]
    v, r = vehicle.steady_chassis(e, p, tyres)
    slopes = bicycle(0.0, [0.0, 0.0, e, v, r], e, p, tyres, (0.0, 0.0))
    assert slopes[3] == pytest.approx(0.0, abs=1e-9) and slopes[4] == pytest.approx(0.0, abs=1e-9)
    assert r < p.V * e / p.l  # Rajamani's car understeers: it turns less than the model says


def test_the_lag_free_car_with_a_disturbance_is_the_closed_form():
    env = LaneKeepLagEnv(xi=0.0, disturbance={"amplitude": 0.02, "channel": "yaw_rate"})
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    for _ in range(50):
        env.step(np.array([0.0]))
    t = 0.5
    np.testing.assert_allclose(env.state, [10.0 * 0.02 * t * t / 2, 0.02 * t, 0.0], atol=1e-12)


def test_kinematic_model_with_a_disturbance_matches_an_ode_solver():
    solve_ivp = _solve_ivp()
    p, d = Params(), 0.3

    def kinematic(t, z, u):
        _, psi, e = z
        return [p.V * math.sin(psi) + d, p.V * e / p.l, (u - e) / p.xi]

    env = LaneKeepLagEnv(model="kinematic", disturbance=d, terminate_on_violation=False)
    env.reset(options={"state": START})
    z = np.array(START)
    for u in COMMANDS[:100]:
        env.step(np.array([u]))
        z = solve_ivp(kinematic, (0, 0.01), z, args=(u,), rtol=1e-12, atol=1e-13).y[:, -1]
    np.testing.assert_allclose(env.state, z, rtol=0, atol=1e-6)  # substeps: second order


@pytest.mark.parametrize("model", ["linear", "kinematic", "dynamic"])
def test_short_lags_and_stiff_tyres_stay_stable_under_every_option(model):
    """Explicit RK4 at 1 ms blew up below a lag of 0.4 ms and with stiff tyres."""
    tyres = {"tyres": {"C_f": 1e12, "C_r": 1e12}} if model == "dynamic" else {}
    for xi in (1e-6, 1e-4, 0.3):
        env = LaneKeepLagEnv(
            model=model,
            xi=xi,
            steer_rate_max=1.0,
            disturbance=0.05,
            terminate_on_violation=False,
            **tyres,
        )
        env.reset(options={"state": [0.0, 0.0, 0.0]})
        for _ in range(300):
            env.step(np.array([0.5]))
        assert np.all(np.isfinite(env.state))
        assert 0.0 < env.state[1] <= 10.0 * 0.5 * 3.0 / 2.7 + 0.05 * 3.0  # at most u's turn
        assert env.state[2] == pytest.approx(0.5, abs=1e-3)  # the wheels reached the command


def test_a_short_lag_behind_a_rate_limit_is_the_rate_limit_alone():
    env = LaneKeepLagEnv(xi=1e-6, steer_rate_max=0.5, terminate_on_violation=False)
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    steering = [math.atan(env.step(np.array([1.0]))[0][2]) for _ in range(200)]
    np.testing.assert_allclose(steering[:150], 0.005 * np.arange(1, 151), atol=1e-6)
    assert steering[-1] == pytest.approx(math.pi / 4, abs=1e-6)  # then held at the command


OPTIONS = [
    {"model": "dynamic", "tyres": "wet"},
    {"steer_rate_max": 0.3},
    {
        "disturbance": {
            "amplitude": 0.05,
            "channel": "yaw_rate",
            "profile": "gusts",
            "gust_period": 0.3,
        }
    },
    {"obs_noise": [0.05, 0.005, 0.005]},
    {"randomize": {"xi": (0.2, 0.6), "V": (5.0, 30.0), "l": (2.4, 3.0)}},
    {"model": "dynamic", "randomize": {"C_f": (5e4, 2e5)}, "obs_noise": 0.01},
]


def _run_single(kwargs, seed, actions):
    env = LaneKeepLagEnv(init_set="lccbf", **kwargs)
    rows = [env.reset(seed=seed)[0]]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        rows.append(np.array([*obs, reward, info["h"]]))
        if terminated or truncated:
            break
    return rows


@pytest.mark.parametrize("kwargs", OPTIONS)
def test_a_seed_fixes_the_trajectory_and_the_vector_env_is_n_single_envs(kwargs):
    actions = np.random.default_rng(1).uniform(-0.3, 0.3, size=(250, 4, 1)).astype(np.float32)
    again = [_run_single(kwargs, 7 + i, actions[:, i]) for i in range(4)]
    singles = [_run_single(kwargs, 7 + i, actions[:, i]) for i in range(4)]
    for a, b in zip(again, singles, strict=True):
        np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    other = _run_single(kwargs, 99, actions[:, 0])
    assert not np.array_equal(other[0], singles[0][0])
    vec = LaneKeepLagVectorEnv(4, init_set="lccbf", **kwargs)
    obs, _ = vec.reset(seed=7)
    np.testing.assert_array_equal(obs, np.array([s[0] for s in singles]))
    for k, a in enumerate(actions, start=1):
        obs, reward, _, _, info = vec.step(a)
        for i, rows in enumerate(singles):
            if k < len(rows):
                got = np.array([*obs[i], reward[i], info["h"][i]])
                np.testing.assert_allclose(got, rows[k], rtol=0, atol=1e-9)


def test_noise_is_on_the_observation_only():
    quiet, noisy = LaneKeepLagEnv(), LaneKeepLagEnv(obs_noise=(0.1, 0.0, 0.0))
    q, n = quiet.reset(seed=3)[0], noisy.reset(seed=3)[0]
    assert n[0] != q[0] and n[1:].tolist() == q[1:].tolist()
    np.testing.assert_array_equal(noisy.state.astype(np.float32)[1:], n[1:])
    assert quiet.measured is quiet.state  # no noise: the sensors read the state itself
    noise = np.array([noisy.step(np.zeros(1))[0][0] - noisy.state[0] for _ in range(2000)])
    assert 0.09 < noise.std() < 0.11 and abs(noise.mean()) < 0.01


def test_gusts_are_held_for_their_period_and_bounded():
    env = LaneKeepLagEnv(
        disturbance={"amplitude": 0.2, "profile": "gusts", "gust_period": 0.1},
        terminate_on_violation=False,
    )
    env.reset(seed=0, options={"state": [0.0, 0.0, 0.0]})
    values = np.array([env.step(np.zeros(1))[4]["disturbance"] for _ in range(100)])
    held = values.reshape(10, 10)
    assert np.all(held == held[:, :1]) and len(set(held[:, 0])) == 10
    assert np.all(np.abs(values) <= 0.2)


def test_a_function_of_time_is_the_disturbance_and_must_keep_its_bound():
    env = LaneKeepLagEnv(disturbance={"amplitude": 0.1, "profile": lambda t: 0.1 * math.sin(t)})
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    assert [env.step(np.zeros(1))[4]["disturbance"] for _ in range(3)] == [
        0.1 * math.sin(t) for t in (0.0, 0.01, 0.02)
    ]
    wild = LaneKeepLagEnv(disturbance={"amplitude": 0.1, "profile": lambda t: 1.0})
    wild.reset()
    with pytest.raises(ValueError, match=r"within amplitude=0\.1"):
        wild.step(np.zeros(1))


def test_randomize_draws_each_episode_and_params_set_it():
    env = LaneKeepLagEnv(model="dynamic", randomize={"xi": (0.2, 0.4), "C_f": (8e4, 2e5)})
    seen = set()
    for seed in range(5):
        env.reset(seed=seed)
        car = env.car_params
        assert 0.2 <= car.xi <= 0.4 and env.params.xi == 0.3
        assert 8e4 <= env.fleet.tyres[0].C_f <= 2e5
        seen.add(car.xi)
    assert len(seen) == 5
    env.reset(seed=0, options={"params": {"xi": 0.35, "V": 12.0}})
    assert (env.car_params.xi, env.car_params.V) == (0.35, 12.0)
    plain, reference = LaneKeepLagEnv(), LaneKeepLagEnv(xi=0.5)
    plain.reset(options={"params": {"xi": 0.5}, "state": START})
    reference.reset(options={"state": START})
    assert plain.car_params.xi == 0.5 and plain.params.xi == 0.3
    for u in COMMANDS[:50]:
        got, expected = plain.step(np.array([u]))[0], reference.step(np.array([u]))[0]
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-6)  # float32 observations


def test_a_randomised_wheelbase_is_the_boxs_too():
    env, longer = LaneKeepLagEnv(randomize={"l": (3.5, 3.5)}), LaneKeepLagEnv(l=3.5)
    state = {"state": [0.0, 0.15, 0.0]}
    assert env.reset(options=state)[1]["margin"] == longer.reset(options=state)[1]["margin"]
    vec = LaneKeepLagVectorEnv(2, randomize={"l": (3.5, 3.5)})
    assert (
        vec.reset(options=state)[1]["margin"].tolist()
        == [longer.reset(options=state)[1]["margin"]] * 2
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"model": "dynamics"}, ValueError, "model='dynamics': must be one of"),
        ({"tyres": "wet"}, ValueError, "only the dynamic model has tyres"),
        ({"model": "dynamic", "tyres": "icy"}, ValueError, "tyres='icy': must be one of"),
        ({"model": "dynamic", "tyres": {"mass": -1.0}}, ValueError, r"mass=-1.0: must lie in"),
        ({"model": "dynamic", "tyres": {"masss": 1.0}}, TypeError, "masss"),
        ({"model": "dynamic", "tyres": 3}, TypeError, "tyres=3: must be"),
        ({"model": "dynamic", "tyres": {"cg_to_rear": 2.7}}, ValueError, "cg_to_rear=2.7: must"),
        ({"steer_rate_max": 0.0}, ValueError, r"steer_rate_max=0.0: must lie in \(0, 100\]"),
        ({"steer_rate_max": math.nan}, ValueError, "steer_rate_max=nan: must be finite"),
        ({"steer_rate_max": "fast"}, TypeError, "steer_rate_max='fast': must be a real number"),
        ({"steer_rate_max": 1.0, "xi": 0.0}, ValueError, "steer_rate_max: a rate limit acts on"),
        ({"disturbance": -20}, ValueError, r"disturbance amplitude=-20.0: must lie in \[-10, 10\]"),
        ({"disturbance": {"amplitude": 0.1, "chanel": "yaw_rate"}}, TypeError, "chanel"),
        ({"disturbance": {"amplitude": 0.1, "profile": "gust"}}, ValueError, "profile='gust'"),
        ({"disturbance": {"amplitude": 0.1, "channel": "roll"}}, ValueError, "channel='roll'"),
        ({"disturbance": {"amplitude": 0.1, "gust_period": 0}}, ValueError, "gust_period=0"),
        ({"disturbance": "wind"}, TypeError, "disturbance='wind': must be a real number"),
        ({"obs_noise": -0.1}, ValueError, r"obs_noise=-0.1: must lie in \[0, 10\]"),
        ({"obs_noise": [0.1, 0.2]}, ValueError, "one standard deviation, or three"),
        ({"obs_noise": "loud"}, TypeError, "obs_noise must hold real numbers"),
        ({"randomize": {"mass": (1, 2)}}, ValueError, "randomize name='mass': must be one of"),
        ({"randomize": {"xi": (0.5, 0.1)}}, ValueError, r"randomize\['xi'\].*low <= high"),
        ({"randomize": {"xi": 0.3}}, ValueError, r"randomize\['xi'\]=0.3: must be a \(low, high\)"),
        ({"randomize": {"C_f": (1e4, 1e5)}}, ValueError, "only the dynamic model has tyres"),
        ({"randomize": {"l": (0.5, 3.0)}}, ValueError, "l_f=0.9: must be < l=0.5"),
        ({"randomize": {"V": (5.0, 1e3)}}, ValueError, r"V=1000.0: must be <= 100"),
        ({"randomize": [("xi", 0.1, 0.2)]}, TypeError, "randomize=.*must be a dict"),
        ({"road": "curve", "disturbance": 0.1}, ValueError, "plant options run on the straight"),
    ],
)
def test_bad_plant_options_are_errors_naming_them(kwargs, error, message):
    with pytest.raises(error, match=message):
        LaneKeepLagEnv(**kwargs)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"params": {"foo": 1.0}}, "params name='foo': must be one of"),
        ({"params": {"xi": -1.0}}, r"xi=-1.0: must be 0 \(the lag-free"),
        ({"params": {"C_f": 1e5}}, r"params\['C_f'\]: only the dynamic model has tyres"),
        ({"params": "xi=0.4"}, "options.*params|params='xi=0.4'"),
    ],
)
def test_bad_reset_params_are_errors_naming_them(options, message):
    with pytest.raises((TypeError, ValueError), match=message):
        LaneKeepLagEnv().reset(options=options)
    with pytest.raises((TypeError, ValueError), match=message):
        LaneKeepLagVectorEnv(2).reset(options=options)


def test_curved_roads_take_no_reset_params():
    with pytest.raises(ValueError, match="curved roads take the env's own parameters"):
        LaneKeepLagEnv(road="curve").reset(options={"params": {"xi": 0.4}})


@pytest.mark.parametrize("kwargs", OPTIONS)
def test_check_env_is_clean_with_each_option(kwargs):
    from gymnasium.utils.env_checker import check_env

    check_env(LaneKeepLagEnv(**kwargs), skip_render_check=True)


def test_noisy_observations_stay_in_the_observation_space():
    from gymnasium.utils.env_checker import check_env

    check_env(LaneKeepLagEnv(obs_noise=1.0), skip_render_check=True)
    env = LaneKeepLagEnv(obs_noise=(0.0, 0.0, 0.05), terminate_on_violation=False)
    env.reset(seed=0, options={"state": [0.0, 0.0, 1.0]})
    for _ in range(100):
        assert env.observation_space.contains(env.step(np.array([1.0]))[0])


def test_a_failed_reset_leaves_the_episode_as_it_was():
    env = LaneKeepLagEnv(model="dynamic")
    env.reset(seed=0)
    before = (env.car_params, env.state.copy(), env.fleet.motion)
    with pytest.raises(ValueError, match="out of lane"):
        env.reset(options={"params": {"l": 5.0}, "state": [1.2, 0.1, 0.0]})
    assert env.car_params is before[0] and np.array_equal(env.state, before[1])
    assert env.fleet.cars[0] is before[0] and env.fleet.motion is before[2]
    vec = LaneKeepLagVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="out of lane"):  # checked for the new car's box
        vec.reset(options={"params": {"l": 5.0}, "state": [0.4, 0.1, 0.0]})
    assert all(c is vec.params for c in vec.fleet.cars)


def test_an_autoreset_renews_the_models_of_the_restarting_cars_only():
    vec = LaneKeepLagVectorEnv(
        3, model="dynamic", randomize={"C_f": (5e4, 2e5), "l": (2.5, 2.9)}, time_limit=0.05
    )
    vec.reset(seed=0)
    before = vec.fleet.motion.Phi.copy()
    for _ in range(6):  # five steps to the time limit, then the autoreset
        vec.step(np.zeros((3, 1), dtype=np.float32))
    after = vec.fleet.motion.Phi
    assert not np.array_equal(after, before)
    for i in range(3):
        single = LaneKeepLagEnv(model="dynamic", randomize={"C_f": (5e4, 2e5), "l": (2.5, 2.9)})
        single.fleet.commit(np.zeros(1, dtype=np.intp), [(vec.fleet.cars[i], vec.fleet.tyres[i])])
        single.fleet.start(np.zeros(1, dtype=np.intp), vec.state[i : i + 1], [None])
        np.testing.assert_allclose(after[i], single.fleet.motion.Phi[0], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"randomize": {"xi": (0.0, 0.3)}}, ValueError, "a drawn lag must be >= 1e-06 s"),
        (
            {"model": "dynamic", "tyres": {"Cf": 1.0}},
            TypeError,
            r"tyres got unknown argument 'Cf' \(did you mean 'C_f'\?\)",
        ),
        ({"disturbance": {"amp": 0.1}}, TypeError, r"disturbance: unknown keys \['amp'\]"),
        ({"disturbance": {"channel": "yaw_rate"}}, TypeError, "needs an 'amplitude'"),
        ({"disturbance": {"amplitude": -0.1, "profile": "gusts"}}, ValueError, r"\[0, 10\]"),
        (
            {"randomize": {"xi": (0.3, 10.0), "V": (10.0, 100.0)}, "init_set": "lccbf"},
            ValueError,
            "init_set='lccbf': none of",
        ),
        ({"road": "curve", "obs_noise": 0.1}, ValueError, "obs_noise: the plant options run"),
    ],
)
def test_more_bad_plant_options(kwargs, error, message):
    with pytest.raises(error, match=message):
        LaneKeepLagEnv(**kwargs)


def test_a_constant_disturbance_takes_either_sign():
    env = LaneKeepLagEnv(disturbance=-0.2, terminate_on_violation=False)
    env.reset(options={"state": [0.0, 0.0, 0.0]})
    assert env.step(np.zeros(1))[4]["disturbance"] == -0.2
    assert env.state[0] == pytest.approx(-0.2 * 0.01, abs=1e-15)


@pytest.mark.parametrize(
    ("profile", "error", "message"),
    [
        (lambda t: "wind", TypeError, "must be a real number"),
        (lambda t: np.zeros(3), ValueError, r"returned shape \(3,\)"),
        (lambda t: True, TypeError, "must be a real number"),
        (lambda t: math.nan, ValueError, "must be finite"),
    ],
)
def test_a_disturbance_function_that_returns_nonsense_is_an_error(profile, error, message):
    env = LaneKeepLagEnv(disturbance={"amplitude": 0.1, "profile": profile})
    env.reset()
    with pytest.raises(error, match=message):
        env.step(np.zeros(1))


def test_a_vector_filter_refuses_to_follow_the_cars():
    from wrappers import vector

    with pytest.raises(TypeError, match="one model for all cars"):
        vector.LCCBFFilter(LaneKeepLagVectorEnv(2), follow_car=True)


def test_an_oversteering_car_beyond_its_critical_speed_is_refused():
    tyres = Tyres(C_r=50_000.0)  # a rear far softer than the front: the car oversteers
    limit = vehicle.critical_speed(Params(), tyres)
    assert 19.0 < limit < 19.5 and vehicle.critical_speed(Params(), Tyres()) == math.inf
    LaneKeepLagEnv(model="dynamic", tyres=tyres, V=0.85 * limit)
    for speed in (0.9 * limit, limit + 0.1):
        with pytest.raises(ValueError, match="oversteers, and from 90% of its critical speed"):
            LaneKeepLagEnv(model="dynamic", tyres=tyres, V=speed)
    with pytest.raises(ValueError, match="oversteers"):  # the softest corner of the range
        LaneKeepLagEnv(model="dynamic", randomize={"C_r": (1e4, 2e5)})


def test_noise_leaves_the_kinematic_cars_path_alone():
    plain, noisy = (
        LaneKeepLagEnv(model="kinematic", terminate_on_violation=False, **kwargs)
        for kwargs in ({}, {"obs_noise": 1e-9})
    )
    for env in (plain, noisy):
        env.reset(options={"state": START})
        for u in COMMANDS[:200]:
            env.step(np.array([u]))
    np.testing.assert_array_equal(plain.state, noisy.state)


def test_the_vector_env_tells_each_cars_parameters():
    vec = LaneKeepLagVectorEnv(3, randomize={"V": (8.0, 12.0)})
    vec.reset(seed=4)
    speeds = [car.V for car in vec.car_params]
    assert len(set(speeds)) == 3 and all(8.0 <= v <= 12.0 for v in speeds)
    assert LaneKeepLagVectorEnv(2).car_params == [Params()] * 2


@pytest.mark.parametrize(
    "options",
    [
        {"model": "dynamic"},
        {"steer_rate_max": 1.0},
        {"disturbance": 0.2},
        {"model": "dynamic", "steer_rate_max": 0.5, "disturbance": 0.1},
    ],
    ids=["dynamic", "rate", "gusts", "all"],
)
def test_a_single_env_with_plant_options_pickles_midway_and_steps_as_the_original(options):
    """Regression: the single env's compiled period was a closure cached on the fleet, and
    pickling the env after a step failed (`single_period.<locals>.<lambda>`)."""
    import pickle

    original = LaneKeepLagEnv(**options)
    original.reset(seed=2)
    for _ in range(5):
        original.step(np.array([0.4], dtype=np.float32))
    twin = pickle.loads(pickle.dumps(original))
    for k in range(20):
        action = np.array([0.4 if k % 7 < 4 else -0.4], dtype=np.float32)
        a, b = original.step(action), twin.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
