"""The corner test that runs Newton's iteration only where a corner can be the farthest: its
bound against every corner's exact offset, and its margin bit for bit the one of every
corner."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env import road
from lanekeep_env.core.params import Params
from lanekeep_env.model import corner_test, curved
from lanekeep_env.road import named as roads

P = Params()
HAIRPIN = road.Road(np.array([0.0, 5.0, 7.0]), np.array([0.0, 0.0, 0.2]))
ROADS = {
    "curve": roads.curve(),
    "tight curve": roads.curve(radius=12.0, clothoid=4.0, arc=10.0),
    "s-curve": roads.s_curve(),
    "spiral": roads.spiral(),
    "curve-jump": roads.curve_jump(),
    "hairpin": HAIRPIN,
}


def every_corner_margin(state: tuple, s: float, p: Params, rd: road.Road) -> float:
    """The margin with Newton's iteration for every corner off the arc: the test before it
    was pruned, in the same floats."""
    y, psi, _ = state
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    kappa, low, high = road.constant_stretch(rd.s, rd.table, s)
    worst = 0.0
    for a, b in curved.corners(p):
        qx, qy = curved.corner_point(a, b, y, cos_psi, sin_psi)
        if curved.on_the_arc(qx, qy, s, kappa, low, high):
            offset = curved.arc_offset(qx, qy, kappa)
        else:
            offset = curved.foot_point(qx, qy, s, rd.s, rd.table)[1]
        worst = max(worst, abs(float(offset)))
    return p.y_max - worst


def _states(rng: np.random.Generator, n: int, length: float) -> list[tuple[tuple, float]]:
    y, psi = rng.uniform(-2.0, 2.0, n), rng.uniform(-0.5, 0.5, n)
    s = rng.uniform(-8.0, length, n)
    return [((float(y[i]), float(psi[i]), 0.0), float(s[i])) for i in range(n)]


@pytest.mark.parametrize("name", list(ROADS))
def test_the_pruned_margin_is_every_corners_bit_for_bit(name: str) -> None:
    rd, rng = ROADS[name], np.random.default_rng(len(name))
    for state, s in _states(rng, 300, float(rd.s[-1]) + 10.0):
        pruned = corner_test.road_margin_of(state, s, P, rd.s, rd.table)
        assert pruned == every_corner_margin(state, s, P, rd), (name, state, s)


def test_the_pruned_margin_is_every_corners_on_random_roads() -> None:
    rng = np.random.default_rng(3)
    batch = roads.RandomRoads(kappa_max=0.1, kappa_rate_max=0.05).draw(rng, 120.0, 60)
    for i, (state, s) in enumerate(_states(rng, 60, 120.0)):
        rd = batch.row(i)
        assert corner_test.road_margin_of(state, s, P, rd.s, rd.table) == every_corner_margin(
            state, s, P, rd
        )


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(list(ROADS)),
    y=st.floats(-2.5, 2.5),
    psi=st.floats(-0.6, 0.6),
    s=st.floats(-10.0, 100.0),
)
def test_a_corners_bound_is_at_least_its_exact_distance(
    name: str, y: float, psi: float, s: float
) -> None:
    """The theorem of `corner_test`: arc offset + S |sigma_A|^3 / 6 >= the exact distance."""
    rd = ROADS[name]
    bend = float(road.curvature_of(rd.s, rd.table, s))
    slope = corner_test._slope_near(rd.s, rd.table, s, y, bend, P)
    exact = curved.corner_offsets(y, psi, s, P, rd)
    for (a, b), offset in zip(curved.corners(P), exact, strict=True):
        qx, qy = curved.corner_point(a, b, y, math.cos(psi), math.sin(psi))
        assert corner_test.corner_bound(qx, qy, bend, slope) >= abs(offset) - 1e-12


def test_newton_runs_only_for_the_corner_that_can_be_farthest(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """On the named curve's clothoid, a car left of the line: its right corners' bounds lie
    below its left corners' offsets, so one Newton iteration (the top bound's) does."""
    calls = []
    newton = curved.foot_point
    monkeypatch.setattr(curved, "foot_point", lambda *a: calls.append(a) or newton(*a))
    rd, state, s = roads.curve(), (0.5, 0.02, 0.0), 18.0
    margin = corner_test.road_margin_of(state, s, P, rd.s, rd.table)
    assert len(calls) == 1
    calls.clear()
    assert margin == every_corner_margin(state, s, P, rd)
    assert len(calls) == 4  # the unpruned test ran Newton for every corner


def test_a_corner_beyond_the_centre_of_curvature_is_never_skipped() -> None:
    assert corner_test.corner_bound(1.0, 6.0, 0.2, 0.0) == math.inf
    assert corner_test._slope_near(HAIRPIN.s, HAIRPIN.table, 6.0, 3.0, 0.2, P) == math.inf
    assert corner_test.corner_bound(0.0, 1.0, 0.2, math.inf) == math.inf  # not inf * 0 = nan


@pytest.mark.parametrize(
    ("rd", "p", "state", "s"),
    [
        (  # a rear corner exactly abeam (qx = 0) where the slope window is unbounded
            road.Road(np.array([0.0, 5.0, 7.0, 7.02]), np.array([0.0, 0.0, 0.2, 0.0])),
            Params(l_r=0.95, w=1.92, y_max=2.5),
            (1.3, -0.7801626091410407, 0.0),
            7.0,
        ),
        (HAIRPIN, Params(l_r=0.95, w=1.92), (2.0, -0.7801626091410407, 0.0), 6.99),
    ],
    ids=["abeam", "hairpin"],
)
def test_a_corner_abeam_on_a_tight_bend_is_not_skipped(
    rd: road.Road, p: Params, state: tuple, s: float
) -> None:
    """Found by an adversarial search: the corner's bound was nan and the corner skipped,
    which put a car out of the lane in it."""
    margin = corner_test.road_margin_of(state, s, p, rd.s, rd.table)
    assert margin == every_corner_margin(state, s, p, rd) < 0.0
