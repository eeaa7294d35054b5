"""The remedies of docs/guarantees.md on the fused path: the every-instant filter with its
disturbance bound, steering-rate box, ISSf term and invariant set, bit for bit the numpy path's
statistics on the straight road; on a curved road (its preview) the numpy path's alone."""

import warnings

import numpy as np
import pytest

from agents import evaluation
from agents.evaluation import Cell, fused
from lanekeep_env import compiled

needs_numba = pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
RATE = {"steer_rate_max": 1.0, "filter_steer_rate_max": 1.0}
GUSTS = {"disturbance": 0.2, "disturbance_profile": "gusts"}


def statistics_of(cell, path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states, counted in the rows
        return evaluation.evaluate(cell, path=path)


@needs_numba
@pytest.mark.parametrize(
    ("controller", "filt", "kwargs"),
    [
        ("bangbang:0.2", "lccbf", {"instants": 8}),
        ("linear", "hocbf", {"instants": 16, "dt": 0.05}),
        ("limit", "lccbf", {"instants": 16, **GUSTS, "disturbance_bound": 0.2}),
        ("bangbang:0.2", "bscbf", {"instants": 5, **RATE}),
        ("linear", "lccbf", {"instants": 5, **RATE, "rate_invariant": True, "dt": 0.01}),
        ("limit", "bscbf", {"instants": 8, **GUSTS, "issf_epsilon": 0.5}),
        ("bangbang:1", "lccbf", {"instants": 8, **RATE, "obs_noise": 0.02}),
    ],
)
def test_each_remedy_runs_fused_bit_for_bit_as_the_numpy_path(controller, filt, kwargs):
    cell = Cell(controller=controller, filter=filt, episodes=60, seed=3, **kwargs)
    assert evaluation.runs_fused(cell)
    numpy_stats, fused_stats = statistics_of(cell, "numpy"), statistics_of(cell, "fused")
    for field in numpy_stats._fields:
        np.testing.assert_array_equal(
            getattr(numpy_stats, field), getattr(fused_stats, field), err_msg=field
        )
    assert fused_stats.active_steps.sum() > 0  # the filter acted: the test can tell


@needs_numba
def test_a_tuned_issf_term_runs_fused_to_round_off():
    """`lam > 0`: numpy's exponential and the C library's differ in the last bit
    (tests/compiled/test_every_instant.py); round-off can grow over an episode, and the counts
    are what the two paths share."""
    kwargs = {"instants": 8, **GUSTS, "issf_epsilon": 0.5, "issf_lambda": 10.0}
    cell = Cell(controller="limit", filter="lccbf", episodes=60, seed=3, **kwargs)
    numpy_stats, fused_stats = statistics_of(cell, "numpy"), statistics_of(cell, "fused")
    for field in ("violated", "singular", "steps", "active_steps"):
        np.testing.assert_array_equal(getattr(numpy_stats, field), getattr(fused_stats, field))
    np.testing.assert_allclose(numpy_stats.min_h, fused_stats.min_h, rtol=0.0, atol=1e-9)


@needs_numba
def test_the_previewed_filter_on_a_curved_road_takes_the_numpy_path():
    cell = Cell(
        controller="linear", filter="lccbf", episodes=4, road="curve-jump", instants=5, preview=0.5
    )
    assert not evaluation.runs_fused(cell)
    with pytest.raises(ValueError, match="path='fused' cannot run"):
        evaluation.evaluate(cell, path="fused")
    design, car = cell.design(), cell.car()
    roads = (evaluation.episode_roads(cell), car.course.narrowed)
    with pytest.raises(ValueError, match="every-instant filter runs fused on the straight road"):
        fused.run(
            evaluation.policies.cell_policy(cell),
            design,
            car.params,
            car.dt,
            car.u_max,
            np.zeros((4, 3)),
            10,
            roads,
        )
