"""The evaluation engine: Wilson intervals, fused = numpy, the paper's ordering, the CLI."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from agents import evaluation, fused
from agents.evaluation import Cell

ROOT = Path(__file__).resolve().parents[1]
needs_numba = pytest.mark.skipif(fused.numba is None, reason="the fast extra (numba) is missing")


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
    lo, hi = evaluation.wilson_interval(k, n)
    assert (lo, hi) == (pytest.approx(low, abs=1e-4), pytest.approx(high, abs=1e-4))


def records_equal(a, b, atol=1e-9):
    for field in a.__dataclass_fields__:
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
        ("limit", "lccbf", False, {"dt": 0.05, "xi_filter": 0.2}),
    ],
)
def test_fused_path_equals_numpy_path(controller, filt, sampled, kwargs):
    cell = Cell(controller=controller, filter=filt, sampled=sampled, episodes=300, seed=4, **kwargs)
    states = evaluation.initial_states(cell)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        numpy_records = evaluation.run_numpy(
            cell, evaluation.make_controller(controller, cell.dt, 4), states
        )
    records_equal(numpy_records, fused.run(cell, states))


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
        ({"init_set": "S"}, "init_set="),
        ({"episodes": 0}, "episodes="),
        ({"xi": -1.0}, "xi="),
        ({"dt": 0.0}, "dt="),
        ({"filter": "bscbf", "xi": 0.0}, "needs xi > 0"),
        ({"filter": "lccbf", "xi_filter": -0.1}, "xi="),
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
        "controller", "filter", "xi", "xi_filter", "V", "dt", "model", "init_set", "episodes",
        "violations", "violation_rate", "ci_low", "ci_high", "singular_rate", "max_abs_delta_deg",
        "mean_abs_delta_deg", "mean_abs_steering_rate_deg_s", "filter_active_fraction", "min_h",
        "mean_final_abs_y",
    }  # fmt: skip
    for row in data:
        assert required <= set(row)
        assert 0 <= row["ci_low"] <= row["violation_rate"] <= row["ci_high"] <= 1
    header = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert required <= set(header)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--filters", "cbff"], "invalid choice"),
        (["--controllers", "pid"], "controller 'pid'"),
        (["--filters"], "expected at least one"),
        (["--episodes", "0"], "episodes=0"),
        (["--xi", "-0.3"], "xi=-0.3"),
        (["--dt", "0"], "dt=0"),
        (["--model", "bicycle"], "invalid choice"),
        (["--xi-filter", "abc"], "could not convert"),
    ],
)
def test_cli_bad_input_gets_a_one_line_error_before_any_work(args, message, tmp_path):
    result = cli(*args, "--out", str(tmp_path / "x"), check=False)
    assert result.returncode == 2
    assert message in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "x.json").exists()
