"""The tyre-model experiments' measurements: the barrier minimum a theorem covers, and the
starts from a robust set."""

import numpy as np
import pytest

from agents.evaluation import Cell
from agents.experiments import tyre_filters, tyre_remedies
from agents.experiments.tyre_filters import BarrierMinimum
from lanekeep_env.model import tyre_lane


def test_the_feasible_minimum_stops_at_each_episode_first_singular_update():
    watch = BarrierMinimum()
    running = np.ones(3, dtype=bool)
    steps = [
        ([0.5, 0.4, -1.0], [False, True, False]),  # the third starts outside its own set
        ([0.3, -0.2, -2.0], [False, False, False]),  # the second is past its singular update
        ([0.1, -0.5, -3.0], [True, False, False]),
        ([-0.1, -0.6, -4.0], [False, False, False]),
    ]
    for barrier, singular in steps:
        watch({"barrier": np.array(barrier), "singular": np.array(singular)}, running)
    assert watch.value == -0.6  # every update of the episodes that started in their set
    assert watch.feasible == 0.1  # up to and including the first singular update, not after
    assert watch.own is not None and watch.own.tolist() == [True, True, False]


def test_the_robust_starts_have_both_barriers_above_the_floor():
    cell = Cell(model="dynamic", dt=0.05, episodes=50, **tyre_remedies.REMEDY_CAR)
    p, tyres, u_max = cell.design().params, cell.design().tyres, cell.car().u_max
    plain = tyre_filters.start_states(cell)
    assert plain.shape == (50, 3)
    np.testing.assert_array_equal(plain, tyre_filters.start_states(cell, 0.0))
    robust = tyre_filters.start_states(cell, 0.03)
    np.testing.assert_array_equal(robust, tyre_filters.start_states(cell, 0.03))  # seeded
    z = tyre_lane.with_steady_chassis(robust, p, tyres)
    own = tyre_lane.tyre_model_filter("lccbf", p, tyres, u_max, None)
    lane = tyre_lane.lane_cbf_of(p, tyres, u_max).barrier
    assert robust.shape == (50, 3) and np.all(own.value(z) >= 0.03)
    assert np.all(lane.value(z[:, list(tyre_lane.CHASSIS)]) >= 0.03)
    assert not np.all(tyre_lane.in_own_set("lccbf", plain, p, tyres, u_max, None, 0.03))
    for bad in (-0.01, 0.0709, float("nan"), float("inf")):  # d = 0.0709: no state above it
        with pytest.raises(ValueError, match=rf"floor={bad}: must lie in \[0, 0.07"):
            tyre_filters.start_states(cell, bad)
    kinematic = Cell(model="linear", dt=0.05, episodes=50)
    with pytest.raises(ValueError, match="a floor is for the tyre-model LCCBF's set"):
        tyre_filters.start_states(kinematic, 0.03)
