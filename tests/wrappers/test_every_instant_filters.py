"""The every-instant filter as the wrappers and the evaluation take it: ``instants=``, its
checks, its numpy path, and the default filters unchanged."""

import warnings

import gymnasium as gym
import numpy as np
import pytest

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents import evaluation
from lanekeep_env import compiled
from lanekeep_env.core.params import Params
from lanekeep_env.model import every_instant, gusts, issf, safety
from lanekeep_env.model.design import design_filter
from wrappers import CBFFilter, LCCBFFilter, arguments
from wrappers import vector as vector_filters


def test_the_single_filter_sends_the_every_instant_command():
    env = LCCBFFilter(gym.make("LaneKeepLag-v0"), instants=16)
    env.reset(seed=1)
    car = env.unwrapped
    for _ in range(100):
        state = car.state.copy()
        _, _, _, _, info = env.step(np.array([1.0], dtype=np.float32))
        h, out = every_instant.every_instant_command(
            env.design.method.value, state, 1.0, env.params, car.u_max, car.dt, 16
        )
        assert (info["barrier"], info["u_filtered"], info["singular"]) == (h, out.u, out.singular)


def test_the_vector_filter_equals_the_single_one_and_runs_in_numpy():
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=6, vectorization_mode="vector_entry_point")
    env = vector_filters.LCCBFFilter(venv, instants=8)
    assert not env.compiled
    env.reset(seed=2)
    states = env.unwrapped.state.copy()
    _, _, _, _, info = env.step(np.ones((6, 1)))
    for i in range(6):
        _, one = env.design.apply(states[i], 1.0)
        assert info["u_filtered"][i] == one.u
    with pytest.raises(ValueError, match="instants= runs in numpy"):
        vector_filters.LCCBFFilter(venv, instants=8, compiled=True)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"instants": 0}, ValueError, "instants=0: must be >= 1"),
        ({"instants": 2.5}, TypeError, "instants=2.5: must be an integer"),
        ({"instants": 4, "sampled": False}, ValueError, "does not take sampled=False"),
        ({"instants": 4, "design": "made"}, TypeError, "design= holds instants already"),
    ],
)
def test_a_bad_instants_is_refused_by_name(kwargs, error, message):
    env = gym.make("LaneKeepLag-v0")
    if kwargs.get("design") == "made":
        kwargs["design"] = design_filter("lccbf", env.unwrapped.params, 0.01, 1.0)
    with pytest.raises(error, match=message):
        LCCBFFilter(env, **kwargs)


def test_a_curved_road_needs_a_preview_and_a_straight_road_takes_none():
    with pytest.raises(ValueError, match="on a curved road needs preview="):
        LCCBFFilter(gym.make("LaneKeepLag-v0", road="curve"), instants=4)
    with pytest.raises(ValueError, match=r"preview=0\.3 on a straight road"):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), instants=4, preview=0.3)
    with pytest.raises(ValueError, match=r"preview=0\.3 needs instants="):
        LCCBFFilter(gym.make("LaneKeepLag-v0", road="curve"), preview=0.3)


def test_both_wrappers_preview_a_curved_road_alike_and_keep_it_in_the_spec():
    kwargs = {"road": "curve-jump", "dt": 0.05}
    single = LCCBFFilter(gym.make("LaneKeepLag-v0", **kwargs), instants=25, preview=0.3)
    venv = gym.make_vec(
        "LaneKeepLag-v0", num_envs=4, vectorization_mode="vector_entry_point", **kwargs
    )
    vector = vector_filters.LCCBFFilter(venv, instants=25, preview=0.3)
    assert single.design == vector.design and single.design.preview == 0.3
    vector.reset(seed=3)
    car = vector.unwrapped
    for _ in range(40):  # across the jump at 10 m
        states, s = car.state.copy(), car.s.copy()
        _, _, _, _, info = vector.step(np.full((4, 1), 1.0))
        for i in range(4):
            _, one = single.design.apply(states[i], 1.0, float(s[i]), car.road.row(i))
            assert info["u_filtered"][i] == one.u
    assert not info["singular"].any()
    rebuilt = gym.make(single.spec)
    assert rebuilt.design == single.design


def test_a_straight_design_or_a_preview_too_long_for_the_episode_is_refused():
    params = gym.make("LaneKeepLag-v0").unwrapped.params
    straight = design_filter("lccbf", params, 0.01, 1.0, instants=5, margin=0.1)  # lane fits
    with pytest.raises(ValueError, match="predicts a straight road"):
        LCCBFFilter(gym.make("LaneKeepLag-v0", road="curve"), design=straight)
    short = gym.make("LaneKeepLag-v0", road="curve-jump", time_limit=1.0)
    with pytest.raises(ValueError, match="longer than the road an episode drives"):
        LCCBFFilter(short, instants=5, preview=3.0)
    with pytest.raises(ValueError, match="longer than the road an episode drives"):
        evaluation.Cell(filter="lccbf", road="curve-jump", instants=5, preview=10.0, V_filter=30.0)


def test_a_preview_whose_margins_leave_no_state_on_the_road_is_refused():
    with pytest.raises(ValueError, match=r"changing at up to 0.1 1/m\^2, leaves no state"):
        LCCBFFilter(
            gym.make("LaneKeepLag-v0", road="curve-jump", dt=0.05), instants=3, preview=0.01
        )


def test_the_default_filter_is_unchanged():
    env = gym.make("LaneKeepLag-v0").unwrapped
    design = design_filter("lccbf", env.params, env.dt, env.u_max)
    assert design.instants is None and design.compiles
    states = np.random.default_rng(0).uniform([-1, -0.2, -0.5], [1, 0.2, 0.5], (200, 3))
    u_d = np.random.default_rng(1).uniform(-1.5, 1.5, 200)
    h, out = design.apply(states, u_d)
    expected = safety.sampled_filter_command(
        design.method.value, states, u_d, design.params, design.u_max, env.dt
    )
    np.testing.assert_array_equal(h, expected[0])
    np.testing.assert_array_equal(out.u, expected[1].u)


def test_an_evaluation_cell_runs_it_fused_where_numba_is():
    cell = evaluation.Cell(filter="lccbf", instants=16, episodes=20, dt=0.05)
    assert evaluation.runs_fused(cell) == (compiled.numba is not None)
    row = evaluation.summarize(cell, evaluation.evaluate(cell))
    assert row["instants"] == 16 and row["violations"] == 0 and row["min_h"] >= 0.0
    with pytest.raises(ValueError, match="instants=16: filter='none' takes none"):
        evaluation.Cell(filter="none", instants=16)


def test_both_wrappers_take_the_disturbance_bound_and_refuse_a_bad_one():
    kwargs = {"instants": 5, "disturbance_bound": 0.2, "disturbance_channel": "yaw_rate"}
    single = LCCBFFilter(gym.make("LaneKeepLag-v0"), **kwargs)
    assert single.design.gust == gusts.Gust("yaw_rate", 0.2)
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert vector_filters.LCCBFFilter(venv, **kwargs).design == single.design
    with pytest.raises(ValueError, match=r"disturbance_bound=-0\.2: must lie in"):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), instants=5, disturbance_bound=-0.2)
    with pytest.raises(ValueError, match="needs instants="):
        vector_filters.LCCBFFilter(venv, disturbance_bound=0.2)


def test_a_cell_gives_its_filter_the_bound_on_its_own_channel():
    cell = evaluation.Cell(
        filter="lccbf",
        instants=5,
        disturbance=0.05,
        disturbance_channel="yaw_rate",
        disturbance_bound=0.05,
        episodes=8,
    )
    assert cell.design().gust == gusts.Gust("yaw_rate", 0.05)
    row = evaluation.summarize(cell, evaluation.evaluate(cell))
    assert row["disturbance_bound"] == 0.05 and row["episodes"] == 8
    with pytest.raises(ValueError, match="needs instants="):
        evaluation.Cell(filter="lccbf", disturbance_bound=0.1)
    with pytest.raises(ValueError, match=r"disturbance_bound=0\.1: filter='none' takes none"):
        evaluation.Cell(filter="none", disturbance_bound=0.1)


def test_both_wrappers_take_the_rate_limit_and_a_design_holds_it():
    env = gym.make("LaneKeepLag-v0", steer_rate_max=1.0)
    single = LCCBFFilter(env, instants=5, steer_rate_max=1.0)
    assert single.design.rate == 1.0
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert vector_filters.LCCBFFilter(venv, instants=5, steer_rate_max=1.0).design == single.design
    with pytest.raises(TypeError, match="design= holds steer_rate_max already"):
        LCCBFFilter(env, design=single.design, steer_rate_max=1.0)
    with pytest.raises(TypeError, match="design= holds disturbance_channel already"):
        LCCBFFilter(env, design=single.design, disturbance_channel="yaw_rate")
    with pytest.raises(ValueError, match="needs instants="):
        vector_filters.BSCBFFilter(venv, steer_rate_max=1.0)
    with pytest.raises(ValueError, match="models no lag"):
        CBFFilter(env, instants=5, steer_rate_max=1.0)
    with pytest.raises(ValueError, match=r"steer_rate_max=2\.0 is faster than the car's motor"):
        LCCBFFilter(env, instants=5, steer_rate_max=2.0)
    with pytest.raises(ValueError, match="is faster than the car's motor"):
        vector_filters.LCCBFFilter(
            gym.make_vec(
                "LaneKeepLag-v0",
                num_envs=2,
                vectorization_mode="vector_entry_point",
                steer_rate_max=0.5,
            ),
            design=single.design,
        )


def test_a_cell_gives_its_filter_the_rate_and_evaluates_it():
    cell = evaluation.Cell(
        filter="lccbf", instants=5, steer_rate_max=2.0, filter_steer_rate_max=2.0, episodes=8
    )
    assert cell.design().rate == 2.0
    assert evaluation.runs_fused(cell) == (compiled.numba is not None)
    row = evaluation.summarize(cell, evaluation.evaluate(cell))
    assert row["filter_steer_rate_max"] == 2.0 and row["violations"] == 0
    with pytest.raises(ValueError, match=r"filter_steer_rate_max=1\.0: filter='none' takes none"):
        evaluation.Cell(filter="none", filter_steer_rate_max=1.0)
    with pytest.raises(ValueError, match=r"filter_steer_rate_max=2\.0 is faster than the car's"):
        evaluation.Cell(filter="lccbf", instants=5, steer_rate_max=1.0, filter_steer_rate_max=2.0)
    with pytest.raises(ValueError, match=r"filter_steer_rate_max=0\.0: must lie in"):
        evaluation.Cell(filter="lccbf", instants=5, filter_steer_rate_max=0.0)


def test_both_wrappers_and_a_cell_take_the_input_to_state_safe_term():
    env = gym.make("LaneKeepLag-v0", disturbance={"amplitude": 0.05, "channel": "yaw_rate"})
    single = LCCBFFilter(env, instants=5, issf_epsilon=0.1, issf_lambda=5.0)
    assert single.design.issf == issf.Issf(0.1, 5.0, "yaw_rate")  # the car's channel
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert vector_filters.LCCBFFilter(venv, instants=5, issf_epsilon=0.1).design.issf.lam == 0
    with pytest.raises(TypeError, match="design= holds issf_epsilon already"):
        LCCBFFilter(env, design=single.design, issf_epsilon=0.1)
    with pytest.raises(ValueError, match="needs instants="):
        vector_filters.LCCBFFilter(venv, issf_epsilon=0.1)
    cell = evaluation.Cell(
        filter="lccbf", instants=5, disturbance=0.2, issf_epsilon=0.1, episodes=8
    )
    assert cell.design().issf == issf.Issf(0.1, 0.0, "lateral_velocity")
    row = evaluation.summarize(cell, evaluation.evaluate(cell))
    assert row["issf_epsilon"] == 0.1 and row["episodes"] == 8
    with pytest.raises(ValueError, match=r"issf_epsilon=0\.1: filter='none' takes none"):
        evaluation.Cell(filter="none", issf_epsilon=0.1)
    with pytest.raises(ValueError, match=r"issf_lambda=2\.0: filter='none' takes none"):
        evaluation.Cell(filter="none", issf_lambda=2.0)


def test_a_cell_previews_its_curved_road_on_the_numpy_path():
    cell = evaluation.Cell(
        filter="lccbf", road="curve-jump", instants=25, preview=0.3, dt=0.05, episodes=12
    )
    assert not evaluation.runs_fused(cell) and cell.design().preview == 0.3
    row = evaluation.summarize(cell, evaluation.evaluate(cell))
    assert row["preview"] == 0.3 and row["violations"] == 0 and row["min_h"] >= 0.0
    with pytest.raises(ValueError, match=r"preview=0\.3: filter='none' takes none"):
        evaluation.Cell(filter="none", road="curve", preview=0.3)


def test_a_design_with_a_preview_is_refused_on_a_straight_road():
    design = design_filter(
        "lccbf", Params(), 0.01, 1.0, road_curvature=0.01, instants=5, preview=0.3, margin=0.1
    )
    with pytest.raises(ValueError, match="this env's road is straight"):
        LCCBFFilter(gym.make("LaneKeepLag-v0"), design=design)
    venv = gym.make_vec("LaneKeepLag-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="this env's road is straight"):
        vector_filters.LCCBFFilter(venv, design=design)


def test_both_wrappers_take_rate_invariant_and_a_design_holds_it():
    env = gym.make("LaneKeepLag-v0", steer_rate_max=1.0)
    single = LCCBFFilter(env, instants=5, steer_rate_max=1.0, rate_invariant=True)
    assert single.design.rate_invariant is True
    venv = gym.make_vec(
        "LaneKeepLag-v0", num_envs=3, vectorization_mode="vector_entry_point", steer_rate_max=1.0
    )
    vector = vector_filters.LCCBFFilter(venv, instants=5, steer_rate_max=1.0, rate_invariant=True)
    assert vector.design == single.design
    with pytest.raises(TypeError, match="design= holds rate_invariant already"):
        LCCBFFilter(env, design=single.design, rate_invariant=True)
    for default in (False, np.False_):  # the default, as a bool of either kind, is not "given"
        assert LCCBFFilter(env, design=single.design, rate_invariant=default).design.rate_invariant
    with pytest.raises(TypeError, match="rate_invariant='yes': must be a bool"):
        LCCBFFilter(env, instants=5, steer_rate_max=1.0, rate_invariant="yes")
    rebuilt = gym.make(gym.envs.registration.EnvSpec.from_json(single.spec.to_json()))
    assert rebuilt.design == single.design


@pytest.mark.parametrize(
    ("env_kwargs", "filter_kwargs", "reason"),
    [
        ({"model": "dynamic"}, {}, "model='dynamic'"),
        ({"model": "kinematic"}, {}, "model='kinematic'"),
        ({"disturbance": 0.1}, {}, "gusts"),
        ({"obs_noise": (0.01, 0.0, 0.0)}, {}, "observation noise"),
        ({"randomize": {"xi": (0.25, 0.35)}}, {}, "randomised cars"),
        ({}, {"xi": 0.25}, "the filter's xi=0.25 .the car's 0.3."),
    ],
)
def test_rate_invariant_on_a_car_its_proof_does_not_cover_warns(env_kwargs, filter_kwargs, reason):
    options = {"instants": 5, "steer_rate_max": 1.0, "rate_invariant": True, **filter_kwargs}
    env = gym.make("LaneKeepLag-v0", steer_rate_max=1.0, **env_kwargs)
    with pytest.warns(arguments.UncoveredCarWarning, match=reason):
        LCCBFFilter(env, **options)
    venv = gym.make_vec(
        "LaneKeepLag-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        steer_rate_max=1.0,
        **env_kwargs,
    )
    with pytest.warns(arguments.UncoveredCarWarning, match=reason):
        vector_filters.LCCBFFilter(venv, **options)


@pytest.mark.parametrize(
    ("disturbance", "bound", "reason"),
    [
        (0.5, 0.1, "its disturbance reaches 0.5 in size"),
        (-0.5, 0.1, "its disturbance reaches 0.5 in size"),  # a constant of either sign
        (-0.1, 0.1, None),
        ({"amplitude": 0.05, "channel": "yaw_rate"}, 0.1, "its disturbance is on 'yaw_rate'"),
        (None, 0.1, None),
        (0.1, 0.1, None),
        ({"amplitude": 0.05, "profile": "gusts"}, 0.1, None),
    ],
)
@pytest.mark.parametrize("model", ["linear", "dynamic"])
def test_a_bound_below_the_cars_disturbance_warns(disturbance, bound, reason, model):
    """The bound-given filter's theorem covers disturbances within its bound on its channel:
    a car whose disturbance reaches beyond it, or drives another channel, is warned of, on
    either model, by the single and the vector filter; a car within it is not."""
    car = {"model": model} | ({"disturbance": disturbance} if disturbance is not None else {})
    options = {"instants": 5, "disturbance_bound": bound}
    if reason and "yaw_rate" in reason:  # the filter's channel is the car's unless given
        options["disturbance_channel"] = "lateral_velocity"
    if model == "dynamic":
        car, options = {**car, "V": 20.0}, {**options, "model": "dynamic"}
    else:
        options["instants"] = 50  # model (3)'s margins at 0.1 m/s need them
    venv = gym.make_vec("LaneKeepLag-v0", 2, vectorization_mode="vector_entry_point", **car)
    for wrapper, env in (
        (LCCBFFilter, gym.make("LaneKeepLag-v0", **car)),
        (vector_filters.LCCBFFilter, venv),
    ):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            wrapper(env, **options)
        said = [str(w.message) for w in caught if w.category is arguments.UncoveredCarWarning]
        if reason is None:
            assert said == []
        else:
            assert len(said) == 1 and reason in said[0] and "disturbance_bound=0.1" in said[0]
            assert caught[0].filename == __file__  # the line that built the filter


def test_rate_invariant_on_its_own_model_does_not_warn():
    env = gym.make("LaneKeepLag-v0", steer_rate_max=1.0, obs_noise=(0.01, 0.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", arguments.UncoveredCarWarning)
        LCCBFFilter(env, instants=5, steer_rate_max=1.0, rate_invariant=True, true_state=True)
        LCCBFFilter(gym.make("LaneKeepLag-v0", steer_rate_max=2.0), instants=5, steer_rate_max=1.0)
        LCCBFFilter(
            gym.make("LaneKeepLag-v0", steer_rate_max=1.0, model="dynamic"),
            instants=5,
            steer_rate_max=1.0,
        )  # without rate_invariant: no proof claimed, no warning
