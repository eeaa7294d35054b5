"""The gust table: each filter's rows, the robust filter's own set, a bound that leaves none."""

import pytest

from agents.experiments import gusts
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, every_instant
from lanekeep_env.model import gusts as model_gusts

BASE = {"episodes": 8, "seed": 3}


def test_the_robust_floor_is_the_larger_of_its_two_floors():
    p, gust = Params(), model_gusts.Gust("lateral_velocity", 0.2)
    held = every_instant.instants(barriers.lccbf_value, p, 0.01, 5, 1.0, gust)
    floor = gusts.robust_floor(p, 0.01, 5, 1.0, gust)
    assert floor == held.own_margin + held.buffer > held.lane_margin


def test_the_robust_filter_from_its_own_set_keeps_every_car_in():
    rows = gusts.variant_rows("robust LCCBF", 0.2, "lateral_velocity", 0.01, 5, BASE)
    assert [r["group"] for r in rows] == ["linear", "adversarial"]
    for row in rows:
        assert row["episodes"] == 8 and row["violations"] == 0 and row["singular"] == 0
        floor = gusts.robust_floor(
            Params(), 0.01, 5, 1.0, model_gusts.Gust("lateral_velocity", 0.2)
        )
        assert row["start_margin"] == model_gusts.start_margin(Params(), floor) > 0.09
        assert row["min_h"] > 0.0


def test_today_s_filter_starts_where_it_always_did():
    rows = gusts.variant_rows("LCCBF", 0.2, "lateral_velocity", 0.01, 5, BASE)
    assert all(r["start_margin"] is None for r in rows)


@pytest.mark.parametrize("variant", ["LCCBF, robust set", "robust LCCBF, from S_lc"])
def test_a_bound_whose_buffer_leaves_no_state_is_a_refused_row(variant):
    (row,) = gusts.variant_rows(variant, 1.0, "lateral_velocity", 0.01, 5, BASE)
    assert "leaves no state" in row["refused"]
    printed = [cell(row) for _, cell in gusts.COLUMNS]
    assert printed[:2] == ["1", variant] and printed[4] == "refused"
