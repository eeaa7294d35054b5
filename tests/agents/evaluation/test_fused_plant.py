"""The plant options on the fused path: bit for bit the numpy path's statistics, option by
option; the draws read ahead are the ones the vector env makes; what cannot run fused is said."""

import warnings

import numpy as np
import pytest
from gymnasium.utils import seeding

from agents import evaluation
from agents.evaluation import Cell, fused_plant
from agents.evaluation.fused_plant import drawn, fusable
from lanekeep_env import compiled
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.plant.fleet import Fleet

needs_numba = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
GUSTS = {"disturbance": 0.3, "disturbance_profile": "gusts"}
NOISE = {"obs_noise": (0.05, 0.005, 0.005)}


def identical(a, b):
    for field in a._fields:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "kwargs"),
    [
        ("linear", "lccbf", {"model": "dynamic", "tyres": "wet", "V": 20.0}),
        ("bangbang:0.2", "bscbf", {"model": "dynamic", "V": 30.0, "dt": 0.05}),
        ("bangbang:0.2", "lccbf", {"steer_rate_max": 0.5}),
        ("limit", "hocbf", {"steer_rate_max": 1.0, "init_set": "hocbf"}),
        ("linear", "cbf", GUSTS),
        ("limit:-1", "lccbf", {"disturbance": 0.3, "disturbance_profile": "constant"}),
        ("bangbang:1", "lccbf", NOISE),
        ("linear", "bscbf", {**NOISE, "true_state": True}),
        ("bangbang:0.2", "none", {"model": "dynamic", "steer_rate_max": 0.5, **GUSTS, **NOISE}),
    ],
)
def test_each_plant_option_runs_fused_bit_for_bit_as_the_numpy_path(controller, filt, kwargs):
    cell = Cell(controller=controller, filter=filt, episodes=60, seed=7, **kwargs)
    assert evaluation.runs_fused(cell)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states, counted in the rows
        numpy_stats = evaluation.evaluate(cell, path="numpy")
    identical(numpy_stats, evaluation.evaluate(cell, path="fused"))


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "kwargs"),
    [
        ("linear", "lccbf", {"tyres": "wet", "V": 20.0}),
        ("bangbang:0.2", "lccbf", {"V": 30.0, "dt": 0.05}),
        ("bangbang:1", "bscbf", {"filter_tyres": "dry", "tyres": "wet"}),  # the wrong tyres
        ("limit", "lccbf", {"steer_rate_max": 0.5, **GUSTS}),
        ("bangbang:0.2", "bscbf", NOISE),  # the sensors, and the true chassis
        ("linear", "lccbf", {**NOISE, "true_state": True, "sampled": False}),
        ("limit:-1", "bscbf", {"sampled": False, "disturbance": 0.2}),
    ],
)
def test_the_tyre_model_filters_run_fused_bit_for_bit_as_the_numpy_path(controller, filt, kwargs):
    cell = Cell(
        controller=controller,
        filter=filt,
        filter_model="dynamic",
        model="dynamic",
        init_set="lccbf",
        episodes=60,
        seed=5,
        **kwargs,
    )
    assert evaluation.runs_fused(cell)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states, counted in the rows
        numpy_stats = evaluation.evaluate(cell, path="numpy")
    fused_stats = evaluation.evaluate(cell, path="fused")
    identical(numpy_stats, fused_stats)
    assert fused_stats.active_steps.sum() > 0  # the filter acted: the test can tell


@needs_numba
def test_a_rate_limit_that_binds_takes_the_substeps_on_the_fused_path():
    """Full lock from a straight start binds a 0.5 rad/s limit: without the substeps the car
    would turn as fast as its lag lets it, and leave the lane another way."""
    cell = Cell(controller="limit", filter="none", episodes=8, steer_rate_max=0.5)
    free = Cell(controller="limit", filter="none", episodes=8)
    limited, unlimited = (evaluation.evaluate(c, path="fused") for c in (cell, free))
    assert (limited.steps > unlimited.steps).all()  # a slower wheel leaves the lane later
    identical(limited, evaluation.evaluate(cell, path="numpy"))


def test_the_draws_read_ahead_are_the_vector_envs():
    n, steps = 5, 230
    gusts = {"amplitude": 0.3, "profile": "gusts", "gust_period": 0.3}
    env = LaneKeepLagVectorEnv(n, autoreset_mode="Disabled", disturbance=gusts, obs_noise=0.02)
    env.reset(seed=11, options={"state": [0.0, 0.0, 0.0]})
    fleet = Fleet(env.plant, env.params, env.dt, n)
    rngs = [seeding.np_random(11 + i)[0] for i in range(n)]
    gusts, noise = fleet.schedule(rngs, steps)
    assert gusts.shape == (n, -(-steps // fleet.gust_every)) and noise.shape == (n, steps, 3)
    for k in range(steps):
        np.testing.assert_array_equal(env.measured, env.state + noise[:, k])
        _, _, _, _, info = env.step(np.zeros(n))
        np.testing.assert_array_equal(info["disturbance"], gusts[:, k // fleet.gust_every])


def test_noise_alone_is_drawn_in_one_call_as_in_chunks():
    env = LaneKeepLagVectorEnv(3, autoreset_mode="Disabled", obs_noise=(0.1, 0.01, 0.02))
    rngs = [np.random.default_rng(np.random.SeedSequence(i)) for i in range(3)]
    again = [np.random.default_rng(np.random.SeedSequence(i)) for i in range(3)]
    at_once = Fleet(env.plant, env.params, env.dt, 3).schedule(rngs, 250)[1]
    chunked = np.concatenate(
        [np.stack([r.normal(size=(100, 3)) for r in again], 0) for _ in range(3)], 1
    )
    np.testing.assert_array_equal(at_once, (chunked * (0.1, 0.01, 0.02))[:, :250])


@pytest.mark.parametrize(
    ("kwargs", "fused"),
    [
        ({"model": "dynamic", **GUSTS, **NOISE, "steer_rate_max": 1.0}, True),
        ({"model": "kinematic"}, False),
        ({"randomize": (("V", 8.0, 12.0),)}, False),
    ],
)
def test_which_plants_are_fusable(kwargs, fused):
    assert fusable(Cell(episodes=4, **kwargs).car().plant) is fused


def test_fewer_episodes_read_the_first_of_the_draws_kept():
    cell = Cell(episodes=40, disturbance=0.3, obs_noise=0.01)
    car = cell.car()
    many = [a.copy() for a in drawn(car.plant, car.params, car.dt, 3, 40, 120)]
    few = drawn(car.plant, car.params, car.dt, 3, 15, 120)
    fresh = Fleet(car.plant, car.params, car.dt, 0).schedule(
        [seeding.np_random(3 + i)[0] for i in range(15)], 120
    )
    assert few[0].shape == (120 // 100 + 1, 40)  # the kept draws, episodes last
    np.testing.assert_array_equal(many[0], few[0])
    np.testing.assert_array_equal(few[0][:, :15], fresh[0].T)
    np.testing.assert_array_equal(few[1][..., :15], np.moveaxis(fresh[1], 0, -1))


def test_draws_are_kept_up_to_a_size_oldest_dropped_first(monkeypatch):
    """Two plants measured in turn (a benchmark's rounds) draw once each, not every round."""
    fused_plant._DRAWN.clear()
    car_a, car_b = (Cell(episodes=10, obs_noise=s).car() for s in (0.01, 0.02))
    first = drawn(car_a.plant, car_a.params, car_a.dt, 0, 10, 50)
    drawn(car_b.plant, car_b.params, car_b.dt, 0, 10, 50)
    assert drawn(car_a.plant, car_a.params, car_a.dt, 0, 10, 50)[1] is first[1]  # kept
    monkeypatch.setattr(fused_plant, "KEEP", first[1].nbytes)  # room for one set only
    drawn(car_b.plant, car_b.params, car_b.dt, 1, 10, 50)
    assert len(fused_plant._DRAWN) == 1  # the newest, however big, stays
