"""The evaluation engine: statistics, Wilson intervals, fused = numpy, the paper's ordering, CLI."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from agents import evaluation
from agents.evaluation import statistics
from agents.evaluation.engine import Cell
from lanekeep_env import compiled
from wrappers.arguments import UncoveredCarWarning

ROOT = Path(__file__).resolve().parents[3]
needs_numba = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")


@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.2775),
        (5, 10, 0.2366, 0.7634),
        (10, 10, 0.7225, 1.0),
        (1, 100, 0.0018, 0.0545),
    ],
)
def test_wilson_interval_matches_known_values(k, n, low, high):
    lo, hi = statistics.wilson_interval(k, n)
    assert (lo, hi) == (pytest.approx(low, abs=1e-4), pytest.approx(high, abs=1e-4))


def records_equal(a, b, atol=1e-9):
    for field in a._fields:
        np.testing.assert_allclose(
            getattr(a, field).astype(float),
            getattr(b, field).astype(float),
            rtol=1e-9,
            atol=atol,
            err_msg=field,
        )


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "sampled", "kwargs"),
    [
        ("linear", "lccbf", True, {}),
        ("linear", "none", True, {}),
        ("limit", "cbf", True, {}),
        ("bangbang", "bscbf", True, {"xi": 0.5}),
        ("linear", "hocbf", False, {"init_set": "hocbf"}),
        ("limit:-1", "lccbf", False, {"dt": 0.05, "xi_filter": 0.2}),
        ("bangbang:0.2", "none", True, {"init_set": "box", "episodes": 1001}),
    ],
)
def test_fused_path_equals_numpy_path(controller, filt, sampled, kwargs):
    kwargs = {"episodes": 300, **kwargs}
    cell = Cell(controller=controller, filter=filt, sampled=sampled, seed=4, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        numpy_stats = evaluation.evaluate(cell, path="numpy")
    fused_stats = evaluation.evaluate(cell, path="fused")
    records_equal(numpy_stats, fused_stats)
    assert fused_stats.steps.dtype == np.int64 and fused_stats.violated.dtype == bool


@needs_numba
def test_the_fused_path_refuses_what_it_cannot_run():
    with pytest.raises(ValueError, match="path='fused' cannot run"):
        evaluation.evaluate(Cell(controller="random", episodes=5), path="fused")
    with pytest.raises(ValueError, match="path='fused' cannot run"):
        evaluation.evaluate(Cell(model="kinematic", episodes=5), path="fused")


@pytest.mark.parametrize("path", ["numpy", pytest.param("fused", marks=needs_numba)])
def test_a_bound_below_the_cells_gusts_is_warned_of_once_on_either_path(path):
    """The filter's proof covers gusts within its bound: a cell whose gusts reach beyond it
    runs with one `UncoveredCarWarning`, pointing at the call, on the numpy path (whose vector
    filter would warn too) and on the fused one (which has no wrapper); a cell within it has
    none."""
    options = {"filter": "lccbf", "instants": 50, "disturbance_bound": 0.1, "episodes": 4}
    for amplitude, warned in ((0.5, True), (0.1, False)):
        cell = Cell(disturbance=amplitude, **options)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            evaluation.evaluate(cell, path=path)
        said = [w for w in caught if w.category is UncoveredCarWarning]
        assert len(said) == int(warned)
        if warned:
            assert "its disturbance reaches 0.5 in size" in str(said[0].message)
            assert said[0].filename == __file__


def test_steering_angle_is_arctan_to_a_few_ulp():
    rng = np.random.default_rng(0)
    e = np.concatenate([rng.uniform(-3, 3, 100_000), rng.uniform(-1e6, 1e6, 1000), [0.0, 1.0]])
    exact = np.arctan(e)
    assert np.all(np.abs(statistics.steering_angle(e) - exact) <= 4 * np.spacing(np.abs(exact)))
    assert statistics.steering_angle(-0.5) == pytest.approx(np.arctan(-0.5), rel=1e-15)


def test_accumulate_keeps_what_ended_episodes_had():
    s = statistics.start(np.array([0.5, 0.5]), np.array([0.1, 0.1]), np.array([0.2, 0.2]))
    after = (np.array([0.4, 0.3]), np.array([0.3, 0.3]), np.array([0.2, 0.2]), np.zeros(2))
    s = statistics.accumulate(s, np.array([True, False]), True, False, True, after, 0.01)
    assert s.violated.tolist() == [True, False] and s.steps.tolist() == [1, 0]
    assert s.min_h.tolist() == [0.4, 0.5] and s.final_abs_y.tolist() == [0.3, 0.2]
    rate = (np.arctan(0.2) - np.arctan(0.1)) / 0.01
    assert s.sum_abs_rate[0] == pytest.approx(rate, rel=1e-12) and s.sum_abs_rate[1] == 0


def rows(**kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return {
            f: evaluation.summarize(
                c := Cell(filter=f, episodes=400, **kwargs), evaluation.evaluate(c)
            )
            for f in evaluation.FILTER_NAMES
        }


def test_a_small_run_reproduces_the_papers_ordering():
    result = rows(init_set="lccbf")
    assert result["none"]["violation_rate"] > 0.3
    assert result["cbf"]["violation_rate"] > 0.1
    assert result["lccbf"]["violations"] == 0 and result["bscbf"]["violations"] == 0
    assert result["hocbf"]["singular_rate"] > 0.3
    assert result["lccbf"]["min_h"] >= -1e-9
    assert result["lccbf"]["ci_high"] < 0.01  # 0 of 400: the interval says so, too


def test_the_numpy_path_takes_any_policy_with_predict():
    from agents import LinearController

    cell = Cell(filter="lccbf", episodes=50)
    a = evaluation.evaluate(cell, LinearController(), path="numpy")
    b = evaluation.evaluate(cell, path="numpy")
    records_equal(a, b, atol=0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"filter": "cbff"}, "filter="),
        ({"controller": "pid"}, "controller="),
        ({"controller": "limit:2"}, "in \\[-1, 1\\]"),
        ({"controller": "bangbang:x"}, "not a number"),
        ({"controller": "linear:1"}, "takes no argument"),
        ({"init_set": "S"}, "init_set="),
        ({"episodes": 0}, "episodes="),
        ({"xi": -1.0}, "xi="),
        ({"dt": 0.0}, "dt="),
        ({"filter": "bscbf", "xi": 0.0}, "needs xi > 0"),
        ({"filter": "lccbf", "xi_filter": -0.1}, "xi="),
        ({"filter": "none", "margin": 0.1}, "settings of a filter, and filter='none'"),
        ({"margin": 0.9}, "margin=0.9: must lie in"),
        ({"model": "dynamic", "tyres": "ice"}, "tyres='ice'"),
        ({"tyres": "wet"}, "only the dynamic model has tyres"),
        ({"steer_rate_max": -1.0}, "steer_rate_max=-1.0"),
        ({"disturbance": 0.1, "disturbance_profile": "storm"}, "profile='storm'"),
        ({"obs_noise": -0.1}, "obs_noise=-0.1"),
        ({"randomize": (("mass", 1.0, 2.0),)}, "randomize name='mass'"),
    ],
)
def test_bad_cells_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Cell(**kwargs)


def cli(*args, check=True):
    return subprocess.run(
        [sys.executable, "scripts/evaluate.py", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=check,
    )


def test_cli_writes_json_and_csv_with_the_schema_and_is_reproducible(tmp_path):
    args = ["--filters", "none", "lccbf", "--controllers", "linear", "random", "--episodes", "200"]
    cli(*args, "--out", str(tmp_path / "a"))
    cli(*args, "--out", str(tmp_path / "b"))
    for suffix in (".json", ".csv"):
        assert (tmp_path / f"a{suffix}").read_bytes() == (tmp_path / f"b{suffix}").read_bytes()
    data = json.loads((tmp_path / "a.json").read_text())
    assert len(data) == 4
    required = {
        "controller",
        "filter",
        "xi",
        "xi_filter",
        "V",
        "dt",
        "model",
        "init_set",
        "episodes",
        "violations",
        "violation_rate",
        "ci_low",
        "ci_high",
        "singular_rate",
        "max_abs_delta_deg",
        "mean_abs_delta_deg",
        "mean_abs_steering_rate_deg_s",
        "filter_active_fraction",
        "min_h",
        "mean_final_abs_y",
    }
    for row in data:
        assert required <= set(row)
        assert 0 <= row["ci_low"] <= row["violation_rate"] <= row["ci_high"] <= 1
    header = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert required <= set(header)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--filters", "cbff"], "invalid choice"),
        (["--controllers", "pid"], "controller='pid'"),
        (["--seed", "-1"], "seed=-1"),
        (
            ["--controllers", "agents/policies/track_none/model.zip", "--dt", "0.01"],
            "own control period",
        ),
        (["--out", ""], "needs a file name"),
        (["--out", "/proc/no/such"], "cannot write"),
        (["--filters"], "expected at least one"),
        (["--episodes", "0"], "episodes=0"),
        (["--xi", "-0.3"], "xi=-0.3"),
        (["--dt", "0"], "dt=0"),
        (["--dt", "1e6"], "dt=1000000.0: must lie in"),
        (["--model", "bicycle"], "invalid choice"),
        (["--xi-filter", "abc"], "neither a lag in s nor"),
        (["--episodes", "10000000000000"], "episodes=10000000000000: must be <="),
        (["--out", "/tmp"], "needs a file name stem"),
    ],
)
def test_cli_bad_input_gets_a_one_line_error_before_any_work(args, message, tmp_path):
    if any(a.endswith(".zip") for a in args):
        pytest.importorskip("stable_baselines3")
    result = cli("--out", str(tmp_path / "x"), *args, check=False)  # a later --out wins
    assert result.returncode == 2
    assert message in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"randomize": (("xi", 0.2, 0.4), ("l", 2.6, 2.8))},
        {"model": "kinematic", "steer_rate_max": 1.0},
        {"model": "kinematic", "filter": "lccbf"},
    ],
)
def test_cells_the_fused_path_cannot_run_take_the_numpy_path_reproducibly(kwargs):
    cell = Cell(controller="limit", episodes=40, **kwargs)
    assert not evaluation.runs_fused(cell)
    a, b = evaluation.evaluate(cell), evaluation.evaluate(cell, path="numpy")
    records_equal(a, b, atol=0)
    if compiled.numba is None:  # the base install: the fused path names its extra first
        with pytest.raises(ImportError, match=r"lanekeep-lag\[fast\]"):
            evaluation.evaluate(cell, path="fused")
    else:
        with pytest.raises(ValueError, match="not kinematic, not randomised"):
            evaluation.evaluate(cell, path="fused")


def test_a_margin_is_the_filters_and_costs_tracking():
    wide = evaluation.evaluate(Cell(controller="limit", episodes=200, disturbance=0.3))
    kept = evaluation.evaluate(Cell(controller="limit", episodes=200, disturbance=0.3, margin=0.3))
    assert wide.violated.sum() > 0 and kept.violated.sum() < wide.violated.sum()


def test_cli_runs_the_plant_axes(tmp_path):
    cli(
        "--filters",
        "lccbf",
        "--model",
        "dynamic",
        "--tyres",
        "dry",
        "wet",
        "--margin",
        "0",
        "0.1",
        "--obs-noise",
        "0.01,0.001,0.001",
        "--episodes",
        "20",
        "--out",
        str(tmp_path / "p"),
    )
    rows = json.loads((tmp_path / "p.json").read_text())
    assert {(r["tyres"], r["margin"]) for r in rows} == {
        ("dry", 0.0),
        ("dry", 0.1),
        ("wet", 0.0),
        ("wet", 0.1),
    }
    assert all(r["obs_noise"] == [0.01, 0.001, 0.001] for r in rows)
    cli(
        "--filters",
        "none",
        "lccbf",
        "--randomize",
        "xi=0.2:0.4",
        "V=8:12",
        "--episodes",
        "8",
        "--out",
        str(tmp_path / "r"),
    )
    rows = json.loads((tmp_path / "r.json").read_text())
    assert all(r["randomize"] == [["xi", 0.2, 0.4], ["V", 8.0, 12.0]] for r in rows)
    bad = cli("--randomize", "xi=0.2", "--out", str(tmp_path / "q"), check=False)
    assert bad.returncode == 2 and "must be name=low:high" in bad.stderr


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "sampled", "kwargs"),
    [
        ("linear", "lccbf", True, {"road": "curve", "radius": 50.0}),
        ("bangbang:0.2", "cbf", True, {"road": "random"}),
        ("limit", "lccbf", False, {"road": "s-curve", "feedforward": "curvature"}),
        ("linear", "none", True, {"road": "curve-jump", "dt": 0.05}),
        ("limit:-1", "hocbf", False, {"road": "spiral", "init_set": "hocbf"}),
        ("linear", "bscbf", True, {"road": "random", "radius": 40.0, "feedforward": "none"}),
    ],
)
def test_fused_path_equals_numpy_path_on_curved_roads(controller, filt, sampled, kwargs):
    cell = Cell(controller=controller, filter=filt, sampled=sampled, seed=3, episodes=200, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        numpy_stats = evaluation.evaluate(cell, path="numpy")
        fused_stats = evaluation.evaluate(cell, path="fused")
    records_equal(numpy_stats, fused_stats, atol=1e-12)


def test_a_curved_cell_checks_its_road():
    with pytest.raises(ValueError, match="road"):
        Cell(road="curvy")
    with pytest.raises(ValueError, match="straight road has no radius"):
        Cell(radius=50.0)
    with pytest.raises(ValueError, match="feedforward"):
        Cell(road="curve", feedforward="some")
    with pytest.raises(ValueError, match="a straight road has none"):
        Cell(feedforward="none")
    with pytest.raises(ValueError, match=r"too sharp|no longer holds"):
        Cell(road="curve", radius=9.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"randomize": (("xi", 0.2, 0.3), ("xi", 0.3, 0.4))}, "a name twice"),
        ({"randomize": (("xi", 0.2, 0.3),), "margin": 0.1}, "a randomised car draws"),
        ({"disturbance_profile": "gust"}, "disturbance_profile='gust'"),
    ],
)
def test_bad_plant_cells_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Cell(**kwargs)


def test_a_cell_keeps_a_noise_list_hashable():
    cell = Cell(obs_noise=[0.1, 0.01, 0.01])
    assert cell.obs_noise == (0.1, 0.01, 0.01)
    assert hash(cell) == hash(Cell(obs_noise=(0.1, 0.01, 0.01)))


def test_cli_refuses_a_filters_setting_without_a_filter(tmp_path):
    result = cli("--filters", "none", "--margin", "0.1", "--out", str(tmp_path / "x"), check=False)
    assert result.returncode == 2 and "are a filter's" in result.stderr


def test_start_margin_draws_the_starts_of_a_margin_for_a_filter_without_one():
    narrowed = evaluation.initial_states(Cell(margin=0.3, episodes=50))
    same = evaluation.initial_states(Cell(start_margin=0.3, episodes=50))
    np.testing.assert_array_equal(narrowed, same)
    assert not np.array_equal(narrowed, evaluation.initial_states(Cell(episodes=50)))
    with pytest.raises(ValueError, match=r"margin=0\.9"):
        Cell(start_margin=0.9)


def test_cells_that_draw_the_same_starts_share_them_and_the_rest_draw_their_own():
    from agents.evaluation import engine

    engine._STARTS.clear()
    a = Cell(controller="linear", filter="lccbf", init_set="lccbf", episodes=50, seed=3)
    b = Cell(controller="limit", filter="cbf", init_set="lccbf", episodes=50, seed=3)
    first = evaluation.initial_states(a)
    first[:] = 0.0  # a caller's copy: what is kept does not change
    fresh = np.random.default_rng(3)
    course = a.car().course
    expected = course.initial_states("lccbf", 50, fresh, course.draw(fresh), 0.0)
    np.testing.assert_array_equal(evaluation.initial_states(b), expected)
    assert len(engine._STARTS) == 1
    other = evaluation.initial_states(Cell(init_set="lccbf", episodes=50, seed=4))
    assert not np.array_equal(other, expected) and len(engine._STARTS) == 2


def test_the_starts_kept_are_bounded_in_bytes(monkeypatch):
    from agents.evaluation import engine

    engine._STARTS.clear()
    monkeypatch.setattr(engine, "STARTS_KEPT", 50 * 24)  # room for one set of 50 states
    for seed in (1, 2, 3):
        evaluation.initial_states(Cell(init_set="lccbf", episodes=50, seed=seed))
    assert len(engine._STARTS) == 1  # the newest stays
