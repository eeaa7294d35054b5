"""The tyre-model experiments' measurements: the barrier minimum a theorem covers, and the
remedies' rows on the dynamic car."""

import numpy as np

from agents.experiments import tyre_filters, tyre_tables
from agents.experiments.tyre_filters import BarrierMinimum, Run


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
    axes = {"disturbance": [{"disturbance": 0.2}], "rate": [{"steer_rate_max": 1.0}]}
    monkeypatch.setattr(tyre_filters, "REMEDY_AXES", axes)
    rows = tyre_filters.remedy_rows(Run(episodes=8, seed=0, dt=0.05))
    assert len(rows) == (3 + 2) * 2  # (today, bound given, ISSf; today, rate-aware) x groups
    names = {(r["axis"], r["remedy"]) for r in rows}
    assert names == {
        ("disturbance", "today"),
        ("disturbance", "bound given"),
        ("disturbance", "ISSf"),
        ("rate", "today"),
        ("rate", "rate-aware"),
    }
    remedies = [r for r in rows if r["remedy"] != "today"]
    assert all(r["instants"] == 25 for r in remedies)
    assert all("instants" not in r for r in rows if r["remedy"] == "today")
    given = {r["remedy"]: r for r in remedies if r["group"] == "linear"}
    assert given["bound given"]["disturbance_bound"] == 0.2 and given["bound given"]["V"] == 20.0
    assert given["ISSf"]["issf_epsilon"] == tyre_filters.ISSF_EPSILON
    assert given["rate-aware"]["filter_steer_rate_max"] == 1.0
    for row in rows:
        if row["remedy"] in ("bound given", "rate-aware"):  # the theorem, up to singular
            assert row["min_barrier_feasible"] is None or row["min_barrier_feasible"] >= 0.0
    starts = {(r["axis"], r["group"], r["starts_in_own_set"]) for r in rows}
    assert len(starts) == 2 * 2  # every filter of a setting from the same starts
    table = tyre_tables.remedies_table(rows, 8)
    gusts = [line for line in table if line.startswith("| 0.05 | gusts 0.2 m/s |")]
    assert [line.split(" | ")[2] for line in gusts] == ["today", "bound given", "ISSf"]
    rates = [line for line in table if line.startswith("| 0.05 | rate 1 rad/s |")]
    assert [line.split(" | ")[2] for line in rates] == ["today", "rate-aware"]
    assert sum(line.startswith("| dt (s) | setting | filter | out |") for line in table) == 2
