"""A cell takes what the env takes: every car parameter, a road object, a controller of one's
own; the fused path agrees with the numpy path on them; a straight-trained policy on a curve
is warned about."""

import dataclasses
import json
import pickle
import warnings

import numpy as np
import pytest

from agents import evaluation
from agents.controllers.linear import LinearController
from agents.evaluation import Cell, roads
from lanekeep_env import compiled
from lanekeep_env.core.params import MODEL_FIELDS
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.road import RandomRoads, Road, curve, to_json
from tests.agents.evaluation import controller_examples
from wrappers import FILTERS

needs_numba = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
EXAMPLES = "tests.agents.evaluation.controller_examples"
BEND = Road(np.array([0.0, 20.0, 40.0, 100.0]), np.array([0.0, 0.0, 0.012, 0.012]), "bend")


def quiet(cell, policy=None, path="numpy"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a filter's singular states
        return evaluation.evaluate(cell, policy, path)


def same(a, b):
    for name in a._fields:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_a_cell_takes_every_car_parameter_of_the_env():
    names = {f.name for f in dataclasses.fields(Cell)}
    assert set(MODEL_FIELDS) <= names
    assert Cell(l=Cell().l) == Cell()  # a default given is the default


def test_a_longer_car_is_the_env_and_filter_built_with_it_stepped_by_hand():
    cell = Cell(controller="limit", filter="cbf", l=3.0, dt=0.05, episodes=2, seed=1)
    stats = quiet(cell)
    assert not np.array_equal(stats.min_h, quiet(dataclasses.replace(cell, l=2.7)).min_h)
    for i, state in enumerate(evaluation.initial_states(cell)):
        env = FILTERS["cbf"](LaneKeepLagEnv(l=3.0, dt=0.05, init_set="lccbf"))
        _, info = env.reset(options={"state": state})
        steps, min_h, done, violated = 0, info["h"], False, False
        while not done:
            _, _, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
            steps, min_h = steps + 1, min(min_h, info["h"])
            done, violated = terminated or truncated, violated or info["violation"]
        assert (stats.steps[i], stats.violated[i]) == (steps, violated)
        assert stats.min_h[i] == pytest.approx(min_h, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"l_f": 3.0}, ValueError, r"l_f=3\.0: must be < l=2\.7"),
        ({"w": 3.6}, ValueError, r"w=3\.6: must be < 2\*y_max"),
        ({"l": "long"}, TypeError, "l="),
        ({"road": BEND, "radius": 50.0}, ValueError, "a road object has its own curvature"),
        ({"road": Road(np.array([0.0, 1.0]), np.zeros(2)), "feedforward": "none"}, ValueError,
         "a straight road has none"),
        ({"road": Road(np.array([0.0, 1.0]), np.zeros((2, 2)))}, ValueError, "not a batch"),
        ({"road": 3}, TypeError, "must be a name of"),
        ({"controller": 3}, TypeError, "object with predict"),
        ({"controller": "no_such_module:Thing"}, ValueError, "no module named 'no_such_module'"),
        ({"controller": f"{EXAMPLES}:Missing"}, ValueError, "has no 'Missing'"),
        ({"controller": f"{EXAMPLES}:NoPredict"}, TypeError, "has no predict"),
        ({"controller": f"{EXAMPLES}:NeedsGain"}, TypeError, r"needs \['gain'\]"),
        ({"controller": "pid"}, ValueError, "module:Class"),
        ({"ll": 3.0}, TypeError, "'ll'"),
    ],
)  # fmt: skip
def test_bad_inputs_are_refused_in_one_line(kwargs, error, message):
    with pytest.raises(error, match=message):
        Cell(**kwargs)


def test_a_road_object_is_its_json_form_and_the_named_road_it_equals():
    road = curve(radius=80.0)
    cell = Cell(road=road, dt=0.05, episodes=10)
    assert cell == Cell(road=to_json(road), dt=0.05, episodes=10)
    assert hash(cell) == hash(Cell(road=to_json(road), dt=0.05, episodes=10))
    assert pickle.loads(pickle.dumps(cell)) == cell
    named = Cell(road="curve", radius=80.0, dt=0.05, episodes=10)
    stats = quiet(cell)
    same(stats, quiet(named))
    row = evaluation.summarize(cell, stats)
    assert row["road"] == "curve" and row["road_json"] == to_json(road)
    assert evaluation.summarize(named, stats)["road_json"] is None
    json.dumps(row)  # a row is JSON


def test_a_random_roads_object_is_the_random_road_of_its_bound():
    cell = Cell(road=RandomRoads(kappa_max=0.02), dt=0.05, episodes=4)
    stats = quiet(cell)
    same(stats, quiet(Cell(road="random", radius=50.0, dt=0.05, episodes=4)))
    row = evaluation.summarize(cell, stats)
    assert row["road"] == "random(kappa_max=0.02)" and row["road_json"]["kappa_max"] == 0.02


def test_road_files_hold_json_or_text(tmp_path):
    (tmp_path / "bend.json").write_text(json.dumps({k: v for k, v in to_json(BEND).items()
                                                    if k != "name"}))  # fmt: skip
    (tmp_path / "bend.txt").write_text(
        "# a bend\ns,kappa\n0, 0\n20 0\n\n40\t0.012 # on\n100 0.012\n"
    )
    for name in ("bend.json", "bend.txt"):
        road = roads.read_road_file(tmp_path / name)
        assert road == BEND and road.name == "bend"
    (tmp_path / "bad.txt").write_text("0 0\n10 x\n")
    (tmp_path / "back.txt").write_text("0 0\n10 0\n5 0\n")
    (tmp_path / "list.json").write_text("[1, 2]")
    for name, message in [
        ("missing.txt", "cannot read it"),
        ("bad.txt", "line 2: '10 x': needs two numbers"),
        ("back.txt", "s must increase"),
        ("list.json", "is an object"),
    ]:
        with pytest.raises(ValueError, match=message):
            roads.read_road_file(tmp_path / name)


def test_a_class_of_ones_own_runs_on_the_numpy_path_as_the_named_one():
    cell = Cell(controller=f"{EXAMPLES}:PredictOnlyLinear", episodes=60)
    assert not evaluation.runs_fused(cell)
    same(quiet(cell, path="auto"), quiet(Cell(episodes=60)))
    assert pickle.loads(pickle.dumps(cell)) == cell
    row = evaluation.summarize(cell, quiet(cell))
    assert row["controller"] == f"{EXAMPLES}:PredictOnlyLinear"


def test_a_class_is_given_the_env_and_the_seed_it_names():
    half = quiet(Cell(controller=f"{EXAMPLES}:HalfLock", filter="none", episodes=20))
    limit = quiet(Cell(controller="limit:0.5", filter="none", episodes=20))
    same(half, limit)
    noisy = Cell(controller=f"{EXAMPLES}:SeededNoise", episodes=20, seed=3)
    same(quiet(noisy), quiet(noisy))
    assert not np.array_equal(quiet(noisy).min_h, quiet(dataclasses.replace(noisy, seed=4)).min_h)


def test_an_object_with_predict_is_a_controller():
    policy = controller_examples.PredictOnlyLinear()
    cell = Cell(controller=policy, episodes=40)
    same(quiet(cell), quiet(Cell(episodes=40)))
    assert pickle.loads(pickle.dumps(cell)).controller.law.P_y == policy.law.P_y
    row = evaluation.summarize(cell, quiet(cell))
    assert row["controller"] == f"{EXAMPLES}:PredictOnlyLinear"
    assert evaluation.runs_fused(Cell(controller=LinearController())) == (
        compiled.numba is not None
    )


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "kwargs"),
    [
        ("limit", "cbf", {"l": 3.0, "l_f": 1.0, "y_max": 2.0}),
        ("linear", "lccbf", {"l": 3.0, "w": 1.7}),
        ("linear", "lccbf", {"road": BEND}),
        ("linear", "lccbf", {"road": BEND, "l": 3.0}),
    ],
)
def test_the_fused_path_runs_car_parameters_and_road_objects_as_numpy_does(
    controller, filt, kwargs
):
    cell = Cell(controller=controller, filter=filt, episodes=200, seed=2, **kwargs)
    assert evaluation.runs_fused(cell)
    same(quiet(cell, path="numpy"), quiet(cell, path="fused"))


def test_a_policy_trained_on_the_straight_road_is_warned_about_on_a_curve():
    policy = controller_examples.StraightTrained()
    cell = Cell(controller=policy, road="curve", radius=100.0, episodes=4)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        quiet(cell)
    (warning,) = [w for w in caught if w.category is UserWarning]  # one for the cell
    assert "trained on road='straight', evaluated on road='curve'" in str(warning.message)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        quiet(Cell(controller=policy, episodes=4))  # straight on straight
        curved = controller_examples.StraightTrained()
        curved.run = {**policy.run, "env_kwargs": {"dt": 0.01, "road": to_json(BEND)}}
        quiet(Cell(controller=curved, road="curve", radius=100.0, episodes=4))
