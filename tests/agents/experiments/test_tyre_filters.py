"""The tyre-model experiments' measurements: the barrier minimum a theorem covers, and the
remedies' rows on the dynamic car."""

import numpy as np
import pytest

from agents.evaluation import Cell
from agents.experiments import tyre_filters, tyre_tables
from agents.experiments.tyre_filters import BarrierMinimum, Run
from lanekeep_env.model import tyre_instants, tyre_lane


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


def test_the_remedy_rows_run_today_and_the_every_instant_filter_from_the_same_starts(
    monkeypatch,
):
    axes = {
        "disturbance": [{"disturbance": 0.2}, {"disturbance": 1.0}],
        "rate": [{"steer_rate_max": 1.0}],
    }
    monkeypatch.setattr(tyre_filters, "REMEDY_AXES", axes)
    record = tyre_filters.remedy_rows(Run(episodes=8, seed=0, dt=0.05))
    refused = [r for r in record if "refused" in r]
    rows = [r for r in record if "refused" not in r]
    # at 0.2 m/s (today, bound given, ISSf; today, bound given from the robust set) x groups,
    # at 1 m/s today and ISSf and a row each saying that the bound's buffer leaves no state;
    # the rate's
    assert len(rows) == 5 * 2 + 2 * 2 + 2 * 2 and len(refused) == 3
    assert sorted((r["remedy"], r["robust_set"], r["disturbance"]) for r in refused) == [
        ("bound given", False, 1.0),
        ("bound given", True, 1.0),
        ("today", True, 1.0),
    ]
    assert all("buffer c_D" in r["refused"] for r in refused)
    names = {(r["axis"], r["remedy"], r["robust_set"]) for r in rows}
    assert names == {
        ("disturbance", "today", False),
        ("disturbance", "bound given", False),
        ("disturbance", "ISSf", False),
        ("disturbance", "today", True),
        ("disturbance", "bound given", True),
        ("rate", "today", False),
        ("rate", "rate-aware", False),
    }
    remedies = [r for r in rows if r["remedy"] != "today"]
    assert all(r["instants"] == 25 for r in remedies)
    assert all("instants" not in r for r in rows if r["remedy"] == "today")
    given = {r["remedy"]: r for r in remedies if r["group"] == "linear" and not r["robust_set"]}
    bound = next(r for r in remedies if r["robust_set"] and r["group"] == "linear")
    assert bound["disturbance_bound"] == 0.2 and bound["V"] == 20.0
    floor = tyre_filters.robust_floor(Run(8, 0, 0.05), {"disturbance": 0.2})
    assert bound["start_floor"] == floor > 0.0
    assert given["ISSf"]["issf_epsilon"] == tyre_filters.ISSF_EPSILON
    assert given["rate-aware"]["filter_steer_rate_max"] == 1.0
    for row in rows:
        assert row["start_floor"] == (floor if row["robust_set"] and row["disturbance"] else 0.0)
        if row["remedy"] == "bound given" and row["robust_set"]:  # the buffer's floor, at least
            assert row["min_barrier_feasible"] >= floor
        if row["remedy"] == "bound given":  # the theorem, up to the first singular update
            assert row["min_barrier_feasible"] >= 0.0
        if row["remedy"] == "rate-aware":  # the theorem, up to the first singular update
            assert row["min_barrier_feasible"] is None or row["min_barrier_feasible"] >= 0.0
    starts = {
        (r["axis"], r.get("disturbance"), r["robust_set"], r["group"], r["starts_in_own_set"])
        for r in rows
    }
    assert {(r["group"], r["starts_in_own_set"]) for r in rows if r["robust_set"]} == {
        ("linear", 8),
        ("adversarial", 8),
    }
    assert len(starts) == 2 * (3 + 1)  # every filter of a setting and start set from the same
    table = tyre_tables.remedies_table(record, 8)
    gusts = [line for line in table if line.startswith("| 0.05 | gusts 0.2 m/s |")]
    assert [line.split(" | ")[2:4] for line in gusts] == [
        ["today", "S_lc ∩ S~"],
        ["bound given", "S_lc ∩ S~"],
        ["ISSf", "S_lc ∩ S~"],
        ["today", f"robust set (c_D = {floor:.3g})"],
        ["bound given", f"robust set (c_D = {floor:.3g})"],
    ]
    strongest = [line for line in table if line.startswith("| 0.05 | gusts 1 m/s |")]
    refusal = (
        "refused: the margins between the instants and the buffer c_D = 0.0986 (d = 0.0709) "
        "leave no state"
    )
    cells = [line.split(" | ")[2:5] for line in strongest]
    assert [cell[:2] for cell in cells] == [
        ["today", "S_lc ∩ S~"],
        ["bound given", "S_lc ∩ S~"],
        ["ISSf", "S_lc ∩ S~"],
        ["today", "robust set"],
        ["bound given", "robust set"],
    ]
    assert cells[1][2] == cells[4][2] == refusal
    assert cells[3][2] == "no robust set" and " / " in cells[0][2] and " / " in cells[2][2]
    assert all(line.count("|") == 11 for line in table if line.startswith("| 0.05"))
    rates = [line for line in table if line.startswith("| 0.05 | rate 1 rad/s |")]
    assert [line.split(" | ")[2] for line in rates] == ["today", "rate-aware"]
    assert (
        sum(line.startswith("| dt (s) | setting | filter | starts | out |") for line in table) == 2
    )


def test_the_robust_starts_have_both_barriers_above_the_floor():
    cell = Cell(model="dynamic", dt=0.05, episodes=50, **tyre_filters.REMEDY_CAR)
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
    with pytest.raises(ValueError, match=r"floor=0\.08: too few states"):
        tyre_filters.start_states(cell, 0.08)  # above d = 0.0709: none


def test_the_parts_are_the_scripts_and_their_rows_come_in_order(monkeypatch):
    calls = []
    fake = {part: (lambda run, part=part: calls.append(part) or [{"part": part}]) for part in "ab"}
    monkeypatch.setattr(tyre_filters, "PART_ROWS", fake)
    assert tyre_filters.part_rows(["b", "a"], Run(1, 0, 0.05)) == [{"part": "b"}, {"part": "a"}]
    assert calls == ["b", "a"]


def test_the_buffer_is_what_keeps_the_bound_given_filter_feasible(monkeypatch):
    """Measured, not proven: from its robust set at 0.5 m/s (dt = 0.01 s), the nominal
    controller's episodes under the bound-given filter meet a singular update far less often
    with the buffer than with it set to 0, from the same starts."""
    run, car = Run(episodes=40, seed=0, dt=0.01), {"disturbance": 0.5}
    floor = tyre_filters.robust_floor(run, car)
    options = {**tyre_filters.REMEDY_CAR, **car, "disturbance_bound": 0.5, "instants": 5}
    settings = {"controller": "linear", "model": "dynamic", "dt": 0.01, "episodes": 40}
    with_buffer = tyre_filters.measured(tyre_filters.quiet(Cell, **settings, **options), floor)
    monkeypatch.setattr(tyre_instants, "lccbf_buffer", lambda *args: 0.0)
    cell = tyre_filters.quiet(Cell, **settings, **options)  # a design of its own: no buffer
    assert cell.design().linear_instants.keep == 0.0
    without = tyre_filters.measured(cell, floor)
    assert with_buffer["starts_in_own_set"] == without["starts_in_own_set"] == 40
    singular = [round(row["singular_rate"] * 40) for row in (with_buffer, without)]
    assert singular[1] >= 5 and singular[0] <= singular[1] / 4, singular
