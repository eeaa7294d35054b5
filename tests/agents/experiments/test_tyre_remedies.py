"""The remedies' rows on the dynamic car: today's filter and the every-instant ones from the
same starts, the bound-given filter's robust set and refusal, the table, and what the buffer
buys."""

import pytest

from agents.evaluation import Cell
from agents.experiments import tyre_filters, tyre_remedies, tyre_tables
from agents.experiments.tyre_filters import Run
from lanekeep_env.model import tyre_instants

RUN = Run(episodes=8, seed=0, dt=0.05)
REFUSAL = "refused: c_D = 0.0986 >= d = 0.0709, no state"


@pytest.fixture(scope="module")
def record():
    """The remedies' rows at 0.2 and 1 m/s and at 1 rad/s, 8 episodes a group, dt = 0.05 s."""
    axes = {
        "disturbance": [{"disturbance": 0.2}, {"disturbance": 1.0}],
        "rate": [{"steer_rate_max": 1.0}],
    }
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(tyre_remedies, "REMEDY_AXES", axes)
        return tyre_remedies.remedy_rows(RUN)


def test_every_remedy_runs_or_is_refused_as_the_axes_say(record):
    refused = [r for r in record if "refused" in r]
    rows = [r for r in record if "refused" not in r]
    # at 0.2 m/s five filters x two groups; at 1 m/s today's and ISSf, and a row each saying
    # that the bound's buffer leaves no state; at 1 rad/s today's and the rate-aware one
    assert len(rows) == 5 * 2 + 2 * 2 + 2 * 2 and len(refused) == 3
    assert sorted((r["remedy"], r["robust_set"], r["disturbance"]) for r in refused) == [
        ("bound given", False, 1.0),
        ("bound given", True, 1.0),
        ("today", True, 1.0),
    ]
    assert all("buffer c_D" in r["refused"] for r in refused)
    assert {(r["axis"], r["remedy"], r["robust_set"]) for r in rows} == {
        ("disturbance", "today", False),
        ("disturbance", "bound given", False),
        ("disturbance", "ISSf", False),
        ("disturbance", "today", True),
        ("disturbance", "bound given", True),
        ("rate", "today", False),
        ("rate", "rate-aware", False),
    }
    every = [r for r in rows if r["remedy"] != "today"]
    assert all(r["instants"] == 25 for r in every)
    assert all("instants" not in r for r in rows if r["remedy"] == "today")


def test_the_rows_carry_their_options_and_floors_and_share_their_starts(record):
    rows = [r for r in record if "refused" not in r and r["group"] == "linear"]
    given = {r["remedy"]: r for r in rows if not r["robust_set"]}
    assert given["bound given"]["disturbance_bound"] == 0.2 and given["bound given"]["V"] == 20.0
    assert given["ISSf"]["issf_epsilon"] == tyre_remedies.ISSF_EPSILON
    assert given["rate-aware"]["filter_steer_rate_max"] == 1.0
    floor = tyre_remedies.robust_floor(RUN, {"disturbance": 0.2})
    assert floor > 0.0
    for row in (r for r in record if "refused" not in r):
        robust = row["robust_set"] and row.get("disturbance") == 0.2
        assert row["start_floor"] == (floor if robust else 0.0)
        if row["remedy"] in ("bound given", "rate-aware"):  # the theorem, to the first singular
            assert row["min_barrier_feasible"] is None or row["min_barrier_feasible"] >= 0.0
        if row["remedy"] == "bound given" and row["robust_set"]:  # and the buffer's floor
            assert row["min_barrier_feasible"] >= floor
    starts = {
        (r["axis"], r.get("disturbance"), r["robust_set"], r["group"], r["starts_in_own_set"])
        for r in record
        if "refused" not in r
    }
    assert len(starts) == 2 * (3 + 1)  # every filter of a setting and start set from the same
    assert {r["starts_in_own_set"] for r in record if r.get("robust_set") and "group" in r} == {8}


def test_the_table_gives_a_row_per_filter_and_starts_and_says_what_is_refused(record):
    floor = tyre_remedies.robust_floor(RUN, {"disturbance": 0.2})
    table = tyre_tables.remedies_table(record, 8)
    gusts = [line for line in table if line.startswith("| 0.05 | gusts 0.2 m/s |")]
    robust = f"robust set (c_D = {floor:.3g})"
    assert [line.split(" | ")[2:4] for line in gusts] == [
        ["today", "S_lc ∩ S~"],
        ["bound given", "S_lc ∩ S~"],
        ["ISSf", "S_lc ∩ S~"],
        ["today", robust],
        ["bound given", robust],
    ]
    strongest = [line.split(" | ")[2:5] for line in table if "| gusts 1 m/s |" in line]
    assert [cell[:2] for cell in strongest] == [
        ["today", "S_lc ∩ S~"],
        ["bound given", "S_lc ∩ S~"],
        ["ISSf", "S_lc ∩ S~"],
        ["today", "robust set"],
        ["bound given", "robust set"],
    ]
    assert strongest[1][2] == strongest[4][2] == REFUSAL
    assert strongest[3][2] == "no robust set" and " / " in strongest[0][2]
    assert all(line.count("|") == 11 for line in table if line.startswith("| 0.05"))
    rates = [line for line in table if line.startswith("| 0.05 | rate 1 rad/s |")]
    assert [line.split(" | ")[2] for line in rates] == ["today", "rate-aware"]
    headers = [line for line in table if line.startswith("| dt (s) |")]
    assert (
        headers
        == [
            "| dt (s) | setting | filter | starts | out | singular "
            "| min barrier, feasible | active | tracking (m) | abs(δ) (deg) |"
        ]
        * 2
    )


def test_the_buffer_is_what_keeps_the_bound_given_filter_feasible(monkeypatch):
    """Measured, not proven: from its robust set at 0.5 m/s (dt = 0.01 s), the nominal
    controller's episodes under the bound-given filter meet a singular update far less often
    with the buffer than with it set to 0, from the same starts."""
    run, car = Run(episodes=40, seed=0, dt=0.01), {"disturbance": 0.5}
    floor = tyre_remedies.robust_floor(run, car)
    options = {**tyre_remedies.REMEDY_CAR, **car, "disturbance_bound": 0.5, "instants": 5}
    settings = {"controller": "linear", "model": "dynamic", "dt": 0.01, "episodes": 40}
    with_buffer = tyre_filters.measured(tyre_filters.quiet(Cell, **settings, **options), floor)
    monkeypatch.setattr(tyre_instants, "lccbf_buffer", lambda *args: 0.0)
    cell = tyre_filters.quiet(Cell, **settings, **options)  # a design of its own: no buffer
    assert cell.design().linear_instants.buffer == 0.0
    without = tyre_filters.measured(cell, floor)
    assert with_buffer["starts_in_own_set"] == without["starts_in_own_set"] == 40
    singular = [round(row["singular_rate"] * 40) for row in (with_buffer, without)]
    assert singular[1] >= 5 and singular[0] <= singular[1] / 4, singular
