"""Bad input of every kind gets a clear error, nothing hangs, nothing emits NaN or hides one."""

import copy
import math
import pickle
import time
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wrappers
import wrappers.vector
from agents.experiments import sampled_period
from lanekeep_env.core import ops
from lanekeep_env.core.params import MODEL_FIELDS, Params
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.model import lane
from lanekeep_env.model.design import LongPeriodWarning, design_filter, sampled_period_limit

SETTINGS = ("dt", "delta_max", "time_limit")
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.sampled_from([1e-300, 5e-324, 1e200, -0.0, 1.7e308, np.float32(0.01), np.int64(2)]),
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from([*MODEL_FIELDS, *SETTINGS]), value=NUMBERS)
def test_any_number_for_any_parameter_is_refused_by_name_or_runs_finite(name, value):
    try:
        env = gym.make("LaneKeepLag-v0", **{name: value})
    except (ValueError, TypeError) as error:
        assert str(error).startswith(f"{name}=") or name in str(error)
        return
    obs, info = env.reset(seed=0)
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        assert math.isfinite(info["h"]) and math.isfinite(info["margin"])
        if terminated or truncated:
            break


FILTER_PARAMETERS = {
    "cbf": ("gamma", "l", "V", "y_max"),
    "lccbf": ("gamma", "xi", "l", "l_f", "l_r", "w", "V", "y_max"),
    "bscbf": ("gamma", "mu", "k_y", "k_psi", "xi"),
    "hocbf": ("gamma", "gamma_ho", "xi"),
}
ANYTHING = st.one_of(NUMBERS, st.text(max_size=3), st.none(), st.booleans(), st.just([1.0]))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    pair=st.sampled_from([(f, n) for f, names in FILTER_PARAMETERS.items() for n in names]),
    value=ANYTHING,
)
def test_any_value_for_any_filter_parameter_is_refused_by_name_or_runs_finite(pair, value):
    filt, name = pair
    try:
        env = wrappers.FILTERS[filt](gym.make("LaneKeepLag-v0"), **{name: value})
    except (ValueError, TypeError) as error:
        assert name in str(error)
        return
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a singular state is reported, not hidden
        for _ in range(20):
            obs, reward, _, _, info = env.step(np.array([1.0], dtype=np.float32))
            assert np.all(np.isfinite(obs)) and math.isfinite(reward)
            assert math.isfinite(info["u_filtered"]) and math.isfinite(info["barrier"])


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(["terminate_on_violation", "init_set", "model", "render_mode"]),
    value=ANYTHING,
)
def test_any_value_for_any_option_is_refused_by_name_or_accepted(name, value):
    try:
        LaneKeepLagEnv(**{name: value})
    except (ValueError, TypeError) as error:
        assert str(error).startswith(f"{name}=")


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"dt": True}, TypeError, "dt=True: must be a real number"),
        ({"dt": "0.01"}, TypeError, "dt='0.01'"),
        ({"terminate_on_violation": "no"}, TypeError, "must be True or False"),
        ({"terminate_on_violation": 1}, TypeError, "must be True or False"),
        ({"init_set": "S"}, ValueError, "init_set='S'"),
        ({"model": 3}, TypeError, "model=3"),
        ({"V": 1e200}, ValueError, "V=1e+200: must be <= 100"),
        ({"y_max": 1e200}, ValueError, "y_max="),
        ({"dt": 1e200}, ValueError, "dt=1e+200"),
        ({"dt": 5e-324}, ValueError, "dt=5e-324"),
        ({"time_limit": 1.7e308}, ValueError, "time_limit="),
        ({"delta_max": math.pi / 2}, ValueError, "delta_max="),
    ],
)
def test_bad_settings_are_refused_with_their_name(kwargs, error, message):
    with pytest.raises(error, match=message.replace("+", r"\+").replace("(", r"\(")):
        LaneKeepLagEnv(**kwargs)


def test_numbers_of_numpys_types_are_accepted_everywhere():
    env = gym.make("LaneKeepLag-v0", dt=np.float32(0.01), l=np.float32(2.7), V=np.int64(10))
    env.reset(seed=np.int64(3))
    env.step(np.array([0.1], dtype=np.float64))
    vec = gym.make_vec("LaneKeepLag-v0", num_envs=np.int64(2))
    vec.reset(seed=np.int64(3))
    assert vec.num_envs == 2 and type(vec.num_envs) is int


@pytest.mark.parametrize(
    "kwargs",
    [
        {"w": 3.4999},
        {"l": 99.0, "l_f": 0.5, "l_r": 0.5, "init_set": "lccbf"},
        {"init_set": "lccbf", "V": 100.0},
        {"init_set": "lccbf", "xi": 10.0},
        {"init_set": "bscbf", "xi": 10.0, "V": 100.0},
        {"delta_max": 1e-3},
    ],
)
def test_tight_settings_never_hang(kwargs):
    start = time.perf_counter()
    try:
        env = gym.make("LaneKeepLag-v0", **kwargs)
        env.reset(seed=0)
    except ValueError as error:
        assert "empty or tiny" in str(error)
    assert time.perf_counter() - start < 10.0


def test_a_set_too_small_to_draw_from_is_an_error_at_reset_too(monkeypatch):
    env = gym.make("LaneKeepLag-v0", xi=10.0, V=100.0)  # the default "box" set is fine
    monkeypatch.setattr(lane, "MAX_DRAWS", 1000)  # S_lc ∩ S~ is a sliver: about 1 in 10^6
    with pytest.raises(ValueError, match="S_lc ∩ S~ lies in it: the set is empty or tiny"):
        env.reset(seed=0, options={"init_set": "lccbf"})
    with pytest.raises(ValueError, match="empty or tiny"):
        lane.sample_initial_states("lccbf", 5, np.random.default_rng(0), env.unwrapped.params, 1.0)


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ([0.0, 1e160, 0.0], r"\|psi\| < pi/2"),
        ([0.0, math.nan, 0.0], "finite"),
        (["0", "0", "0"], "must hold real numbers"),
        ([0.0, 0.0], "shape"),
    ],
)
def test_bad_states_are_refused(state, message):
    env = gym.make("LaneKeepLag-v0")
    with pytest.raises((ValueError, TypeError), match=message):
        env.reset(options={"state": state})


def test_reset_takes_a_state_or_a_set_not_both_and_checks_the_set():
    env = gym.make("LaneKeepLag-v0")
    with pytest.raises(ValueError, match="not both"):
        env.reset(options={"state": [0, 0, 0], "init_set": "nonsense"})
    with pytest.raises(ValueError, match="init_set='nonsense'"):
        env.reset(options={"init_set": "nonsense"})


@pytest.mark.parametrize("action", ["0.5", np.array(["0.5"]), np.array([True]), [[0.1, 0.2]]])
def test_actions_that_are_not_one_number_are_refused(action):
    env = gym.make("LaneKeepLag-v0")
    env.reset(seed=0)
    with pytest.raises((TypeError, ValueError), match="action"):
        env.unwrapped.step(action)


def test_vector_actions_must_be_one_command_per_env():
    vec = gym.make_vec("LaneKeepLag-v0", num_envs=4)
    vec.reset(seed=0)
    vec.step(np.zeros((4, 1)))
    vec.step(np.zeros(4))
    for bad in (np.zeros((2, 2)), np.zeros((1, 4)), np.zeros((4, 1, 1))):
        with pytest.raises(ValueError, match=r"shape \(4, 1\)"):
            vec.step(bad)


@pytest.mark.parametrize(
    "mask", [[0, 1], np.array([0, 1, 0, 1]), np.ones(3, dtype=bool), np.ones((4, 1), dtype=bool)]
)
def test_reset_mask_must_be_a_boolean_array_of_one_flag_per_env(mask):
    vec = gym.make_vec("LaneKeepLag-v0", num_envs=4, autoreset_mode="Disabled")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"reset_mask must be a boolean array of shape \(4,\)"):
        vec.reset(options={"reset_mask": mask})


def test_a_boolean_reset_mask_redraws_exactly_its_envs():
    vec = gym.make_vec("LaneKeepLag-v0", num_envs=4, autoreset_mode="Disabled")
    vec.reset(seed=0)
    for _ in range(5):
        vec.step(np.zeros((4, 1)))
    before = vec.unwrapped.state.copy()
    vec.reset(options={"reset_mask": np.array([False, True, False, False])})
    after = vec.unwrapped.state
    assert (after[[0, 2, 3]] == before[[0, 2, 3]]).all() and (after[1] != before[1]).any()
    assert vec.unwrapped.steps.tolist() == [5, 0, 5, 5]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda env: wrappers.LCCBFFilter(env, sampled="no"), "sampled='no'"),
        (lambda env: wrappers.BSCBFFilter(env, k_y=-0.8), "k_y=-0.8: must be > 1e-06"),
        (lambda env: wrappers.LCCBFFilter(env, gamma=True), "gamma=True"),
        (lambda env: wrappers.LCCBFFilter(env, gama=1.0), "unknown argument 'gama'"),
    ],
)
def test_bad_filter_arguments_are_refused(make, message):
    with pytest.raises((TypeError, ValueError), match=message):
        make(gym.make("LaneKeepLag-v0"))


def test_nan_never_passes_a_safety_comparison():
    assert ops.short_of(math.nan, 0.0) and not ops.short_of(0.0, 0.0)
    np.testing.assert_array_equal(
        ops.short_of(np.array([math.nan, -1.0, 1.0]), 0.0), [True, True, False]
    )


@pytest.mark.parametrize("name", list(wrappers.FILTERS))
def test_gymnasiums_checker_passes_on_every_filter(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a singular HOCBF state warns
        check_env(wrappers.FILTERS[name](gym.make("LaneKeepLag-v0")), skip_render_check=True)


@pytest.mark.parametrize("filt", ["none", *wrappers.FILTERS])
@pytest.mark.parametrize("task", ["center", "track"])
def test_gymnasiums_checker_passes_on_the_ppo_stack(filt, task):
    pytest.importorskip("stable_baselines3")
    from agents.rl import ppo

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's own note that the stack is wrapped
        check_env(ppo.make_env(filt, task), skip_render_check=True)


@pytest.mark.parametrize("clone", [copy.deepcopy, lambda env: pickle.loads(pickle.dumps(env))])
def test_a_copied_filter_steps_as_the_original(clone):
    original = wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0"))
    original.reset(seed=1)
    twin = clone(original)
    for _ in range(30):
        a = original.step(np.array([1.0], dtype=np.float32))
        b = twin.step(np.array([1.0], dtype=np.float32))
        assert a[4]["u_filtered"] == b[4]["u_filtered"]


def test_params_survive_a_copy_with_their_cached_constants():
    p = Params(xi=0.2)
    clone = pickle.loads(pickle.dumps(p))
    assert clone == p and hash(clone) == hash(p)


def test_the_sampled_period_limit_is_the_measured_rule():
    p = Params()  # Table I: min(0.3 s, 2.7 m / 10 m/s) / 2
    assert sampled_period_limit(p) == pytest.approx(0.135)
    assert sampled_period_limit(Params(xi=0.05)) == pytest.approx(0.025)
    assert sampled_period_limit(Params(xi=0.0)) == pytest.approx(0.135)


@pytest.mark.parametrize(
    ("kwargs", "warns"),
    [
        ({"dt": 0.1}, False),
        ({"dt": 0.135}, False),
        ({"dt": 0.2}, True),
        ({"dt": 0.05, "xi": 0.05}, True),
        ({"dt": 0.02, "xi": 0.05}, False),
    ],
)
def test_a_sampled_lccbf_warns_beyond_its_measured_period(kwargs, warns):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs))
        wrappers.vector.LCCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=2, **kwargs))
        wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs), sampled=False)  # never warns
    long = [w for w in caught if issubclass(w.category, LongPeriodWarning)]
    assert len(long) == (2 if warns else 0)
    assert all(w.filename == __file__ for w in long)  # it points at the line that built it


def test_at_the_limit_the_sampled_filter_keeps_h_nonnegative_between_updates_too():
    """The measurement behind the rule, at Table I and at a short lag, on fewer states."""
    for p in (Params(), Params(xi=0.05, V=20.0)):
        dt = sampled_period_limit(p)
        min_h, min_margin = sampled_period.worst_case(
            lane.sample_initial_states("lccbf", 300, np.random.default_rng(5), p, 1.0), p, dt, 8
        )
        assert min_h >= -1e-9 and min_margin >= 0, (p, dt, min_h)


def test_the_vector_env_checks_every_state_as_the_single_env_does():
    vec = gym.make_vec("LaneKeepLag-v0", num_envs=3)
    good = [0.0, 0.0, 0.0]
    for bad, message in (
        ([0.0, 1e160, 0.0], "psi"),
        ([0.0, 0.0, math.inf], "finite"),
        (["a", "b", "c"], "real numbers"),
    ):
        with pytest.raises((ValueError, TypeError), match=message):
            vec.reset(options={"state": [good, bad, good]})


ENV = LaneKeepLagEnv
REPRODUCERS = {  # what an adversarial run found, each now a clear TypeError or ValueError
    "huge int": (lambda: ENV(V=10**400), "V="),
    "huge int gain": (
        lambda: wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0"), gamma=10**400),
        "gamma=",
    ),
    "options not a dict": (lambda: ENV().reset(options=5), "options=5"),
    "options a string": (lambda: ENV().reset(options="state"), "options="),
    "options with an int key": (lambda: ENV().reset(options={1: 0}), "string keys"),
    "string action of shape (1,)": (lambda: _stepped(ENV()).step(np.array(["abc"])), "action"),
    "object action": (lambda: _stepped(ENV()).step(np.array([None])), "action"),
    "nested action": (lambda: _stepped(ENV()).step([[0.1]]), "action"),
    "too many envs": (lambda: LaneKeepLagVectorEnv(10**30), "num_envs="),
    "ragged vector actions": (
        lambda: _stepped(LaneKeepLagVectorEnv(3)).step([[0], [0, 1], [0]]),
        "actions",
    ),
    "autoreset mode": (lambda: LaneKeepLagVectorEnv(3, autoreset_mode="foo"), "autoreset_mode="),
    "float seed": (lambda: LaneKeepLagVectorEnv(3).reset(seed=1.5), "seed="),
    "abstract filter": (lambda: wrappers.SafetyFilter(ENV()), "names no barrier"),
    "design without Params": (lambda: design_filter("lccbf", None, 0.01, 1.0), "car="),
    "design dt 0": (lambda: design_filter("lccbf", Params(), 0.0, 1.0), "dt=0.0"),
    "design u_max nan": (lambda: design_filter("lccbf", Params(), 0.01, math.nan), "u_max="),
    "design overrides": (
        lambda: design_filter("lccbf", Params(), 0.01, 1.0, overrides=5),
        "overrides=",
    ),
    "compiled flag": (
        lambda: wrappers.vector.LCCBFFilter(LaneKeepLagVectorEnv(3), compiled="no"),
        "compiled=",
    ),
}


def _stepped(env):
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("case", list(REPRODUCERS))
def test_what_an_adversarial_run_found_is_a_clear_error(case):
    make, message = REPRODUCERS[case]
    with pytest.raises((TypeError, ValueError), match=message):
        make()


def test_seeds_of_numpys_unsigned_types_do_not_wrap_around():
    vec = LaneKeepLagVectorEnv(3)
    vec.reset(seed=np.uint8(255))
    other = LaneKeepLagVectorEnv(3)
    other.reset(seed=[255, 256, 257])
    np.testing.assert_array_equal(vec.state, other.state)


def test_a_sampled_numpy_bool_is_a_bool():
    wrappers.LCCBFFilter(gym.make("LaneKeepLag-v0"), sampled=np.True_)
