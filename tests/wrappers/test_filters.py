"""The safety-filter wrappers: info, parameters, errors, the paper's claims and Theorem 2."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from agents import LinearController
from agents.controllers.rollout import rollout
from lanekeep_env.core.params import Params
from lanekeep_env.core.scenario import PAPER_STATES
from lanekeep_env.model import barriers, lane
from wrappers import FILTERS, BSCBFFilter, CBFFilter, HOCBFFilter, LCCBFFilter

CONTROLLER = LinearController()


def filtered(name, sampled=True, **env_kwargs):
    return FILTERS[name](gym.make("LaneKeepLag-v0", **env_kwargs), sampled=sampled)


def run(name, state, sampled=True, **env_kwargs):
    env = (
        gym.make("LaneKeepLag-v0", **env_kwargs)
        if name is None
        else filtered(name, sampled, **env_kwargs)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return rollout(CONTROLLER, env, state)


@pytest.mark.parametrize("name", list(FILTERS))
@pytest.mark.parametrize("sampled", [True, False])
def test_step_info_reports_what_the_filter_did(name, sampled):
    env = filtered(name, sampled)
    env.reset(options={"state": list(PAPER_STATES["heading-out"])})
    seen_active = False
    for _ in range(100):
        before = env.unwrapped.state.copy()
        _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))  # steer out, hard
        assert info["u_nominal"] == 1.0
        assert info["u_filtered"] == info["u"]  # what was sent is what the car got
        assert -1.0 <= info["u_filtered"] <= 1.0
        assert info["filter_active"] == (info["u_filtered"] != 1.0)
        assert info["barrier"] == pytest.approx(env.method.value(before, env.params))
        assert isinstance(info["singular"], bool)
        seen_active |= info["filter_active"]
    assert seen_active


def test_filter_works_under_other_wrappers_and_needs_a_lanekeep_env():
    env = LCCBFFilter(gym.wrappers.RecordEpisodeStatistics(gym.make("LaneKeepLag-v0")))
    env.reset(seed=0)
    env.step(np.zeros(1, dtype=np.float32))
    with pytest.raises(TypeError, match="LaneKeepLag"):
        LCCBFFilter(gym.make("Pendulum-v1"))


def test_gains_default_to_table_i_and_model_symbols_can_differ_from_the_car():
    env = gym.make("LaneKeepLag-v0", xi=0.3)
    assert BSCBFFilter(env).params == Params()
    mismatched = LCCBFFilter(env, xi=0.2, gamma=2.0)
    assert (mismatched.params.xi, mismatched.params.gamma) == (0.2, 2.0)
    assert env.unwrapped.params.xi == 0.3
    assert HOCBFFilter(env, gamma_ho=3.0).params.gamma_ho == 3.0


def test_the_lag_free_filter_models_no_lag():
    assert CBFFilter(gym.make("LaneKeepLag-v0", xi=0.5)).params.xi == 0.0
    with pytest.raises(TypeError, match="xi"):
        CBFFilter(gym.make("LaneKeepLag-v0"), xi=0.3)


@pytest.mark.parametrize(
    ("cls", "kwargs"),
    [(LCCBFFilter, {"mu": 1.0}), (CBFFilter, {"k_y": 0.8}), (BSCBFFilter, {"gama": 1.0})],
)
def test_unknown_filter_parameters_are_rejected(cls, kwargs):
    with pytest.raises(TypeError, match="unknown argument"):
        cls(gym.make("LaneKeepLag-v0"), **kwargs)


@pytest.mark.parametrize(
    ("typo", "meant"),
    [
        ("margn", "margin"),
        ("sampeld", "sampled"),
        ("feed_forward", "feedforward"),
        ("truestate", "true_state"),
        ("follow_cars", "follow_car"),
        ("gama", "gamma"),
        ("xii", "xi"),
    ],
)
def test_a_typo_of_any_filter_argument_names_the_one_meant(typo, meant):
    message = rf"unknown argument '{typo}' \(did you mean '{meant}'\?\).*the options \['sampled'"
    with pytest.raises(TypeError, match=message):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), **{typo: 0.1})


def test_bad_filter_parameter_values_are_rejected():
    with pytest.raises(ValueError, match=r"^gamma=-1"):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), gamma=-1.0)


@pytest.mark.parametrize("cls", [BSCBFFilter, HOCBFFilter])
def test_filters_that_divide_by_the_lag_need_one(cls):
    with pytest.raises(ValueError, match="needs xi > 0"):
        cls(gym.make("LaneKeepLag-v0", xi=0.0))
    with pytest.raises(ValueError, match="needs xi > 0"):
        cls(gym.make("LaneKeepLag-v0"), xi=0.0)
    LCCBFFilter(gym.make("LaneKeepLag-v0", xi=0.0))  # the lag-free limit of LCCBF is fine


def test_nan_nominal_command_raises():
    env = filtered("lccbf")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], dtype=np.float32))


@pytest.mark.parametrize("sampled", [True, False])
def test_hocbf_goes_singular_near_the_centre_with_large_e(sampled):
    env = filtered("hocbf", sampled)
    obs, _ = env.reset(options={"state": list(PAPER_STATES["centre-steered"])})
    singular_commands = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(300):
            obs, _, _, _, info = env.step(CONTROLLER.predict(obs)[0])
            assert all(math.isfinite(v) for v in obs) and math.isfinite(info["u_filtered"])
            if info["singular"]:
                singular_commands.append(info["u_filtered"])
    assert singular_commands
    said = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(said) == 1 and "no command within the steering limit meets" in said[0]
    assert "rate box" not in said[0] and said[0].count(",") >= 2  # the state (y_R, psi, e)
    # Away from L_g h_ho = 0 exactly, the infinite demand (31) is sent saturated.
    assert any(abs(u) == 1.0 for u in singular_commands)


@pytest.mark.parametrize("sampled", [True, False])
def test_paper_claims(sampled):
    for state in PAPER_STATES.values():
        assert run(None, state).violated  # the nominal controller (4) leaves the lane
        for name in ("lccbf", "bscbf"):
            traj = run(name, state, sampled)
            assert not traj.violated and not traj.singular and traj.h.min() >= 0
    # Fig. 2(a): the lag-free filter keeps the lag-free car in S but lets the lagged car leave it.
    crossing = PAPER_STATES["crossing"]
    assert run("cbf", crossing, sampled, xi=0.0).h.min() >= 0
    assert run("cbf", crossing, sampled).h.min() < 0
    # Fig. 4: BSCBF stays safe but steers harder than LCCBF.
    for key, ratio in (("heading-out", 1.5), ("offset", 1.1)):
        bs, lc = run("bscbf", PAPER_STATES[key], sampled), run("lccbf", PAPER_STATES[key], sampled)
        assert np.abs(bs.steering_deg).max() > ratio * np.abs(lc.steering_deg).max()
    # (30)-(31): the HOCBF filter goes singular.
    assert run("hocbf", PAPER_STATES["centre-steered"], sampled).singular


def test_lccbf_and_bscbf_never_reach_the_default_steering_limit():
    limit = math.degrees(math.atan(1.0))
    for state in PAPER_STATES.values():
        for name in ("lccbf", "bscbf"):
            assert np.abs(run(name, state).steering_deg).max() < limit / 4


# Theorem 2 under a zero-order hold ------------------------------------------------------------

H_TOLERANCE = 1e-9
"""Round-off allowance: an active filter drives h_lc onto 0 itself, up to the last few bits."""


@st.composite
def states_in_s_lc_and_s(draw):
    """A state of S_lc ∩ S~ with |e| <= 1, boundary points included (Table I)."""
    p = Params()
    a, b, c, d = p.lane_cbf_coefficients
    chol = np.linalg.cholesky(-np.array([[c, b / 2], [b / 2, a]]))
    radius = draw(st.floats(0.0, 1.0))
    angle = draw(st.floats(0.0, 2 * math.pi))
    y, psi = math.sqrt(d) * radius * np.linalg.solve(chol.T, [math.cos(angle), math.sin(angle)])
    y_hat = y + p.xi * p.V * psi  # (20); psi_hat must then keep h(y_hat, psi_hat) >= 0
    discriminant = (b * y_hat) ** 2 - 4 * a * (c * y_hat**2 + d)
    assume(discriminant >= 0)
    roots = sorted((-b * y_hat + s * math.sqrt(discriminant)) / (2 * a) for s in (1, -1))
    psi_hat = roots[0] + draw(st.floats(0.0, 1.0)) * (roots[1] - roots[0])
    e = (psi_hat - psi) * p.l / (p.xi * p.V)
    assume(abs(e) <= 1.0)
    state = np.array([y, psi, e])
    assume(barriers.lane_cbf(state, p) >= 0 and barriers.lccbf_value(state, p) >= 0)
    return state


def nominal_sequences():
    constant = st.sampled_from([1.0, -1.0]).map(lambda u: [u])
    bang_bang = st.tuples(st.sampled_from([1.0, -1.0]), st.integers(1, 60)).map(
        lambda sp: [sp[0]] * sp[1] + [-sp[0]] * sp[1]
    )
    random = st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=50)
    return st.one_of(constant, bang_bang, random)


@pytest.mark.parametrize("dt", [0.01, 0.02, 0.05, 0.1])
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(state=states_in_s_lc_and_s(), commands=nominal_sequences())
def test_theorem_2_lccbf_keeps_the_car_in_the_lane_for_whole_episodes(dt, state, commands):
    env = LCCBFFilter(gym.make("LaneKeepLag-v0", dt=dt))
    env.reset(options={"state": state})
    for k in range(env.unwrapped.max_steps):
        _, _, terminated, truncated, info = env.step(
            np.array([commands[k % len(commands)]], np.float32)
        )
        assert info["h"] >= -H_TOLERANCE, f"h={info['h']} at step {k}"
        assert info["margin"] >= 0 and not terminated
        assert info["barrier"] >= -H_TOLERANCE and not info["singular"]
    assert truncated


def test_the_instantaneous_filter_only_approximates_theorem_2_under_a_hold():
    """Measured: the paper's (24)-(25) evaluated at each update, with the command held."""
    worst = {}
    for dt in (0.01, 0.1):
        env = LCCBFFilter(
            gym.make("LaneKeepLag-v0", dt=dt, terminate_on_violation=False), sampled=False
        )
        states = lane.sample_initial_states("lccbf", 30, np.random.default_rng(0), Params(), 1.0)
        worst_h, worst_margin = np.inf, np.inf
        for state in states:
            env.reset(options={"state": state})
            for _ in range(env.unwrapped.max_steps):
                info = env.step(np.array([1.0], np.float32))[4]
                worst_h, worst_margin = min(worst_h, info["h"]), min(worst_margin, info["margin"])
        worst[dt] = worst_h, worst_margin
    assert -1e-3 < worst[0.01][0] < 0 and worst[0.01][1] > 0  # h dips a little, box stays in
    assert worst[0.1][1] < 0  # at 0.1 s the box leaves the lane


@settings(max_examples=80, deadline=None)
@given(
    margin=st.floats(0.0, 0.6),
    y=st.floats(-1.0, 1.0),
    psi=st.floats(-0.2, 0.2),
    kappa=st.sampled_from([0.0, 0.01, 0.02]),
    s=st.floats(0.0, 80.0),
)
def test_with_a_margin_h_keeps_every_corner_that_far_inside(margin, y, psi, kappa, s):
    """The filter's lane, narrowed by ``margin`` (and for the road's curvature): where its h is
    >= 0, every corner is at least ``margin`` inside the car's lane, straight or curved."""
    from lanekeep_env.model import curved
    from lanekeep_env.model.design import design_filter
    from lanekeep_env.road import named as roads

    rd = roads.straight() if kappa == 0 else roads.curve(radius=1 / kappa)
    design = design_filter("lccbf", Params(), 0.01, 1.0, road_curvature=kappa, margin=margin)
    if barriers.lane_cbf((y, psi, 0.0), design.params) >= 0:
        assert curved.road_margin((y, psi, 0.0), s, Params(), rd) >= margin - 1e-12


def test_lccbf_with_a_margin_keeps_the_car_that_far_inside_under_full_lock():
    env = LCCBFFilter(gym.make("LaneKeepLag-v0", terminate_on_violation=False), margin=0.3)
    starts = lane.sample_initial_states("lccbf", 20, np.random.default_rng(0), env.params, 1.0)
    for k, start in enumerate(starts):
        env.reset(options={"state": start})
        for _ in range(300):
            u = 1.0 if k % 2 else -1.0
            *_, info = env.step(np.array([u], dtype=np.float32))
            assert info["margin"] >= 0.3 - 1e-6


@pytest.mark.parametrize(
    ("margin", "error", "message"),
    [
        (-0.1, ValueError, "margin"),
        (math.nan, ValueError, "margin"),
        ("0.1", TypeError, "margin"),
        (True, TypeError, "margin"),
        (0.85, ValueError, "room the lane leaves"),
    ],
)
def test_a_bad_margin_is_refused_by_name(margin, error, message):
    with pytest.raises(error, match=message):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), margin=margin)


def test_a_filter_reads_the_noisy_state_unless_told_the_true_one():
    kwargs = {"obs_noise": (0.05, 0.005, 0.005), "init_set": "lccbf"}
    for true_state in (False, True):
        env = LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs), true_state=true_state)
        env.reset(seed=2)
        car = env.unwrapped
        for _ in range(20):
            seen = car.state.copy() if true_state else car.measured.copy()
            _, _, _, _, info = env.step(np.array([0.3], dtype=np.float32))
            assert info["barrier"] == barriers.lccbf_value(seen, env.params)
        assert not np.array_equal(car.measured, car.state)


def test_a_vector_filter_reads_the_noisy_state_unless_told_the_true_one():
    from wrappers import vector

    for true_state in (False, True):
        env = vector.LCCBFFilter(
            gym.make_vec("LaneKeepLag-v0", num_envs=3, obs_noise=0.02),
            true_state=true_state,
            compiled=False,
        )
        env.reset(seed=2)
        car = env.unwrapped
        seen = (car.state if true_state else car.measured).copy()
        _, _, _, _, info = env.step(np.full((3, 1), 0.3, dtype=np.float32))
        expected = barriers.lccbf_value(seen, env.design.params)
        np.testing.assert_array_equal(info["barrier"], expected)


def test_the_filters_model_stays_the_envs_unless_it_follows_the_car():
    kwargs = {"randomize": {"xi": (0.1, 0.6), "V": (8.0, 12.0)}}
    fixed = LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs))
    follows = LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs), follow_car=True)
    for seed in range(3):
        fixed.reset(seed=seed)
        follows.reset(seed=seed)
        car = follows.unwrapped.car_params
        assert (fixed.params.xi, fixed.params.V) == (0.3, 10.0)
        assert (follows.params.xi, follows.params.V) == (car.xi, car.V) != (0.3, 10.0)
    with pytest.raises(TypeError, match="follow_car='yes': must be True or False"):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), follow_car="yes")


def test_a_filter_takes_a_design_made_beforehand_and_runs_it():
    from lanekeep_env.model.design import design_filter
    from wrappers import vector as vector_filters

    env = gym.make("LaneKeepLag-v0", dt=0.05)
    car = env.unwrapped
    design = design_filter("lccbf", car.params, car.dt, car.u_max, margin=0.1)
    given, built = (
        LCCBFFilter(env, design=design),
        LCCBFFilter(gym.make("LaneKeepLag-v0", dt=0.05), margin=0.1),
    )
    assert given.design is design and built.design == design
    for wrapper in (given, built):
        wrapper.reset(options={"state": [0.3, 0.05, 0.0]})
    for command in (1.0, 1.0, -1.0, 0.3):
        a, b = given.step(np.array([command])), built.step(np.array([command]))
        assert np.array_equal(a[0], b[0]) and a[4]["u_filtered"] == b[4]["u_filtered"]
    cars = gym.make_vec("LaneKeepLag-v0", 3, vectorization_mode="vector_entry_point", dt=0.05)
    assert vector_filters.LCCBFFilter(cars, design=design).design is design


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"design": "lccbf"}, TypeError, "must be a FilterDesign"),
        ({"margin": 0.1}, TypeError, "holds margin already"),
        ({"gamma": 2.0}, TypeError, "holds params already"),
        ({"sampled": False}, TypeError, "holds sampled already"),
        ({"follow_car": True}, TypeError, "holds follow_car already"),
    ],
)
def test_a_design_with_settings_of_its_own_beside_it_is_refused(kwargs, error, message):
    from lanekeep_env.model.design import design_filter

    car = gym.make("LaneKeepLag-v0").unwrapped
    kwargs = {"design": design_filter("lccbf", car.params, car.dt, car.u_max), **kwargs}
    with pytest.raises(error, match=message):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), **kwargs)


def test_a_design_for_another_filter_or_car_is_refused():
    from lanekeep_env.model.design import design_filter
    from wrappers import BSCBFFilter

    car = gym.make("LaneKeepLag-v0").unwrapped
    with pytest.raises(ValueError, match="design is for barrier 'lccbf', not 'bscbf'"):
        BSCBFFilter(
            gym.make("LaneKeepLag-v0"), design=design_filter("lccbf", car.params, 0.01, 1.0)
        )
    with pytest.raises(ValueError, match=r"design is for hold=0\.05 s"):
        LCCBFFilter(
            gym.make("LaneKeepLag-v0"), design=design_filter("lccbf", car.params, 0.05, 1.0)
        )


def test_a_cell_builds_its_car_and_its_design_once_and_ships_neither():
    import pickle

    from agents.evaluation import Cell

    cell = Cell(filter="lccbf", episodes=4)
    assert cell.car() is cell.car() and cell.design() is cell.design()
    shipped = pickle.loads(pickle.dumps(cell))
    assert shipped == cell and "_car" not in shipped.__dict__
    assert shipped.design() == cell.design()


def test_a_filter_from_a_design_rebuilds_from_its_spec_with_that_design():
    from lanekeep_env.model.design import design_filter

    env = gym.make("LaneKeepLag-v0")
    car = env.unwrapped
    design = design_filter(
        "lccbf", car.params, car.dt, car.u_max, overrides={"xi": 0.2}, margin=0.1
    )
    rebuilt = gym.make(LCCBFFilter(env, design=design).spec)
    assert rebuilt.design == design


def test_a_design_for_a_wider_lane_than_the_roads_is_refused():
    from lanekeep_env.model.design import design_filter
    from lanekeep_env.road import curve

    car = gym.make("LaneKeepLag-v0").unwrapped
    straight = design_filter("lccbf", car.params, car.dt, car.u_max)
    with pytest.raises(ValueError, match="wider than this road's lane narrowed"):
        LCCBFFilter(gym.make("LaneKeepLag-v0", road=curve(radius=50)), design=straight)
    curved = gym.make("LaneKeepLag-v0", road=curve(radius=50))
    fitting = design_filter("lccbf", car.params, car.dt, car.u_max, road_curvature=0.02)
    assert LCCBFFilter(curved, design=fitting).design is fitting
