"""The every-instant filter on a curved road with a preview: the previewed curvature against a
quadrature, its rates and the hold's bounds against numerical derivatives, the command against
brute force over `u`, and the guarantee (h >= 0 and the previewed barrier >= 0 between the
updates) as a property of episodes on roads with curvature jumps."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.evaluation import Cell
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, curved, gusts, hold_bounds, lane, preview
from lanekeep_env.model.design import design_filter
from lanekeep_env.model.gusts import NO_GUST
from lanekeep_env.road import Road, curvature, curve_jump, lane_within
from tests.reference import command_pattern

U_MAX = 1.0
GRID = np.linspace(-U_MAX, U_MAX, 40001)
JUMPY = Road([0.0, 8.0, 8.1, 30.0, 30.05, 55.0, 55.2], [0.0, 0.0, 0.02, 0.02, -0.01, -0.01, 0.0])
"""Jumps up, across and back, steeper than the lag can follow (0.2 and 0.6 1/m^2)."""
ROADS = {"curve-jump": curve_jump(), "jumpy": JUMPY}


def mean_curvature(rd: Road, s: float, distance: float) -> float:
    """The mean of kappa over [s, s + distance] by a dense trapezoid rule (independent of K1)."""
    at = np.linspace(s, s + distance, 200001)
    kappa = curvature(rd, at)
    return float(np.sum((kappa[1:] + kappa[:-1]) / 2.0) * (at[1] - at[0]) / distance)


@pytest.mark.parametrize("rd", list(ROADS.values()), ids=list(ROADS))
@pytest.mark.parametrize("distance", [0.5, 3.0, 12.0])
def test_the_previewed_curvature_is_the_mean_over_the_preview(rd, distance):
    for s in (0.0, 7.9, 8.05, 9.5, 29.0, 30.02, 54.0, 70.15, 90.0):
        got = preview.previewed_curvature(rd.s, rd.table, s, distance)
        assert got == pytest.approx(mean_curvature(rd, s, distance), abs=1e-9)


@pytest.mark.parametrize("rd", list(ROADS.values()), ids=list(ROADS))
@pytest.mark.parametrize("distance", [0.5, 3.0])
def test_the_reference_rates_bound_its_numerical_derivatives(rd, distance):
    bounds = preview.RoadBounds(rd.max_curvature, rd.max_curvature_slope, distance)
    slope_most, curvature_most = preview.reference_rates(bounds)
    s = np.linspace(0.0, 80.0, 400001)
    kappa = preview.previewed_curvature(rd.s, rd.table, s, distance)
    first = np.diff(kappa) / np.diff(s)
    second = np.diff(first) / np.diff(s)[1:]
    assert np.max(np.abs(first)) <= slope_most * (1.0 + 1e-6)
    assert np.max(np.abs(first)) >= 0.5 * slope_most  # the bound is not vacuous
    # The second derivative exists almost everywhere: a kink of kappa' lands in one difference.
    assert np.quantile(np.abs(second), 0.999) <= curvature_most * (1.0 + 1e-6)


def road_states(p: Params, n: int, seed: int, rd: Road) -> np.ndarray:
    """States of S_lc ∩ S~ of the lane narrowed for the road."""
    narrowed = lane_within(p, rd.max_curvature)
    return lane.sample_initial_states("lccbf", n, np.random.default_rng(seed), narrowed, U_MAX)


@pytest.mark.parametrize("rd", list(ROADS.values()), ids=list(ROADS))
@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_the_hold_box_bounds_each_component_along_holds_on_the_road(rd, dt):
    """|x|, |dx/dt| and |d^2x/dt^2| of (y_R, psi, e - l kappa_P) by central differences along
    exact holds, from states with h >= 0 at arc lengths that cross the jumps."""
    p, distance = lane_within(Params(), rd.max_curvature), 3.0
    bounds = preview.RoadBounds(rd.max_curvature, rd.max_curvature_slope, distance)
    box = hold_bounds.hold_box(p, dt, U_MAX, NO_GUST, bounds)
    rng = np.random.default_rng(3)
    x = road_states(Params(), 300, 3, rd)
    s = rng.uniform(0.0, 75.0, len(x))
    u = rng.choice([-U_MAX, U_MAX, 0.0], size=len(x))

    def reference(t: float) -> np.ndarray:
        (y, psi, e), s_t = curved.propagate(x, s, u, p, t, "linear", rd)
        return np.stack(
            [y, psi, e - p.l * preview.previewed_curvature(rd.s, rd.table, s_t, distance)]
        )

    step = 1e-5
    for t in np.linspace(2 * step, dt - 2 * step, 7):
        at = [reference(float(t + k * step)) for k in (-1, 0, 1)]
        rate = (at[2] - at[0]) / (2 * step)
        second = (at[0] - 2.0 * at[1] + at[2]) / (step * step)
        assert np.all(np.abs(at[1]).max(axis=1) <= box[0] * (1.0 + 1e-6))
        assert np.all(np.abs(rate).max(axis=1) <= box[1] * (1.0 + 1e-6) + 1e-6)
        # a kink of kappa' can fall inside one second difference: it is bounded between them
        assert np.all(np.quantile(np.abs(second), 0.99, axis=1) <= box[2] * (1.0 + 1e-6) + 1e-6)


def conditions_on_grid(state, s, rd, dt, count, p, distance) -> np.ndarray:
    """Which commands of GRID the filter may send, by brute force: those keeping the
    previewed barrier above its decaying floor and h above its margin at every instant, and of
    them those keeping the present one above the margin too, where any does; the margins from
    the filter's own bound."""
    value = barriers.lccbf_value
    bounds = preview.RoadBounds(rd.max_curvature, rd.max_curvature_slope, distance)
    own, lane_margin = hold_bounds.road_margins(value, p, dt, count, U_MAX, NO_GUST, bounds)
    reference = preview.previewed_curvature(rd.s, rd.table, s, distance)
    b_now = float(value((state[0], state[1], state[2] - p.l * reference), p))
    ok, present = np.ones(GRID.size, dtype=bool), np.ones(GRID.size, dtype=bool)
    starts, s_all = np.tile(state, (GRID.size, 1)), np.full(GRID.size, s)
    for t in dt * np.arange(1, count + 1) / count:
        (y, psi, e), s_t = curved.propagate(starts, s_all, GRID, p, float(t), "linear", rd)
        ahead = preview.previewed_curvature(rd.s, rd.table, s_t, distance)
        floor = own + math.exp(-p.gamma * t) * (b_now - own)
        ok &= value((y, psi, e - p.l * ahead), p) >= floor
        present &= value((y, psi, e - p.l * curvature(rd, s_t)), p) >= own
        ok &= barriers.lane_cbf((y, psi, e), p) >= lane_margin
    return ok & present if np.any(ok & present) else ok


@pytest.mark.parametrize(("dt", "count"), [(0.02, 8), (0.1, 32)])
def test_the_command_is_the_nearest_one_meeting_every_condition(dt, count):
    rd, distance = JUMPY, 3.0
    p = lane_within(Params(), rd.max_curvature)
    design = design_filter(
        "lccbf",
        Params(),
        dt,
        U_MAX,
        road_curvature=rd.max_curvature,
        instants=count,
        preview=distance / p.V,
    )
    assert design.params == p
    rng = np.random.default_rng(4)
    states = road_states(Params(), 60, 4, rd)[:40]
    arc = rng.choice([6.0, 7.9, 8.05, 29.8, 30.0, 54.9, 20.0], size=len(states))
    nominal = rng.uniform(-1.5, 1.5, size=len(states))
    spacing, served = GRID[1] - GRID[0], 0
    for state, s, u_d in zip(states, arc, nominal, strict=True):
        _, out = design.apply(state, u_d, s, rd)
        ok = GRID[conditions_on_grid(state, s, rd, dt, count, p, distance)]
        assert out.singular == (ok.size == 0)
        if ok.size:
            served += 1
            assert out.u == pytest.approx(ok[np.argmin(np.abs(ok - u_d))], abs=2 * spacing)
    assert served >= 30


def test_a_batch_on_a_road_equals_a_loop_of_single_states():
    rd = JUMPY
    design = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=rd.max_curvature, instants=8, preview=0.3
    )
    rng = np.random.default_rng(5)
    states = road_states(Params(), 30, 5, rd)
    s, u_d = rng.uniform(0.0, 60.0, len(states)), rng.uniform(-1.5, 1.5, len(states))
    h, out = design.apply(states, u_d, s, rd)
    for i in range(len(states)):
        one_h, one = design.apply(states[i], float(u_d[i]), float(s[i]), rd)
        assert (one_h, one.u, one.active, one.singular) == (
            h[i],
            out.u[i],
            out.active[i],
            out.singular[i],
        )


def worst_of_road_episode(design, x: np.ndarray, rd: Road, commands) -> tuple:
    """`(min previewed barrier, min h, singular steps)` over 32 instants of every hold."""
    p, dt = design.params, float(design.hold)
    distance = design.preview * p.V
    s, worst_b, worst_h, singular = np.zeros(len(x)), math.inf, math.inf, 0
    for u_d in commands:
        _, out = design.apply(x, u_d, s, rd)
        singular += int(np.sum(out.singular))
        for t in dt * np.arange(1, 33) / 32:
            (y, psi, e), s_t = curved.propagate(x, s, out.u, Params(), float(t), "linear", rd)
            beyond = (y, psi, e - p.l * preview.previewed_curvature(rd.s, rd.table, s_t, distance))
            worst_b = min(worst_b, float(np.min(barriers.lccbf_value(beyond, p))))
            worst_h = min(worst_h, float(np.min(barriers.lane_cbf((y, psi, e), p))))
        x, s = np.stack([y, psi, e], axis=-1), s_t
    return worst_b, worst_h, singular


@settings(max_examples=12, deadline=None)
@given(
    road=st.sampled_from(list(ROADS)),
    dt=st.sampled_from([0.01, 0.05, 0.1]),
    ahead=st.sampled_from([0.3, 0.6]),
    seed=st.integers(0, 2**16),
    pattern=st.sampled_from(["lock", "bang-bang", "random"]),
)
def test_theorem_h_and_the_previewed_barrier_stay_nonnegative_at_every_instant(
    road, dt, ahead, seed, pattern
):
    """From S_lc ∩ S~ of the narrowed lane where the margins hold, under adversarial commands
    across the jumps, while no update is singular, h and the previewed barrier are >= 0 at 32
    instants inside every hold."""
    worst_b, worst_h, singular = episodes_from_own_set(ROADS[road], dt, ahead, seed, pattern)
    if singular == 0:
        assert worst_b >= -1e-12 and worst_h >= -1e-12


def episodes_from_own_set(rd: Road, dt: float, ahead: float, seed: int, pattern: str, **options):
    """`worst_of_road_episode` of the every-instant LCCBF with a preview (and ``options``) on
    ``rd``, from states of S_lc ∩ S~ where its margins (and a gust's buffer) hold, over 7 s
    of the command ``pattern``, past every jump."""
    count = max(1, round(dt / 0.005))
    design = design_filter(
        "lccbf",
        Params(),
        dt,
        U_MAX,
        road_curvature=rd.max_curvature,
        instants=count,
        preview=ahead,
        **options,
    )
    p, gust = design.params, design.gust
    bounds = preview.RoadBounds(rd.max_curvature, rd.max_curvature_slope, ahead * p.V)
    own, lane_margin = hold_bounds.road_margins(
        barriers.lccbf_value, p, dt, count, U_MAX, gust, bounds
    )
    keep = own + (gusts.buffer(p, gust) if gust.bound else 0.0)
    x = road_states(Params(), 40, seed, rd)
    x = x[(barriers.lccbf_value(x, p) >= keep) & (barriers.lane_cbf(x, p) >= lane_margin)]
    rng, steps = np.random.default_rng(seed), round(7.0 / dt)
    commands = command_pattern(pattern, len(x), dt, steps, rng)
    return worst_of_road_episode(design, x, rd, commands)


def test_todays_filter_lets_h_below_zero_between_updates_where_this_one_does_not():
    """On curve-jump at dt = 0.05 s the one-step filter's h dips below 0 from states where the
    previewing one's stays above: the property above can fail."""
    rd, dt = curve_jump(), 0.05
    x = road_states(Params(), 400, 7, rd)
    commands = [np.where(np.arange(len(x)) % 2 == 0, 1.5, -1.5)] * 160  # lock, past both jumps
    today = design_filter("lccbf", Params(), dt, U_MAX, road_curvature=rd.max_curvature)
    p, s, worst, y = today.params, np.zeros(len(x)), math.inf, x
    for u_d in commands:
        _, out = today.apply(y, u_d, s, rd)
        for t in dt * np.arange(1, 33) / 32:
            (a, b, c), s_t = curved.propagate(y, s, out.u, Params(), float(t), "linear", rd)
            worst = min(worst, float(np.min(barriers.lane_cbf((a, b, c), p))))
        y, s = np.stack([a, b, c], axis=-1), s_t
    assert worst < -1e-5
    design = design_filter(
        "lccbf", Params(), dt, U_MAX, road_curvature=rd.max_curvature, instants=25, preview=0.3
    )
    worst_b, worst_h, singular = worst_of_road_episode(design, x, rd, commands)
    assert singular == 0 and worst_b >= 0.0 and worst_h >= 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"instants": 8, "preview": -0.1}, "preview=-0.1"),
        ({"instants": 8, "preview": 0.0}, "preview=0.0"),
        ({"instants": 8, "preview": 11.0}, "preview=11.0"),
        ({"instants": 8, "preview": "0.3"}, "preview"),
        ({"preview": 0.3}, "preview=0.3 needs instants"),
        ({"instants": 8}, "needs preview="),
        ({"instants": 8, "preview": 0.3, "feedforward": "curvature"}, "feedforward='curvature'"),
    ],
)
def test_each_bad_preview_is_refused_by_name(kwargs, match):
    with pytest.raises((TypeError, ValueError), match=match):
        design_filter("lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, **kwargs)


def test_a_preview_on_a_straight_road_is_refused():
    with pytest.raises(ValueError, match="straight road"):
        design_filter("lccbf", Params(), 0.05, U_MAX, instants=8, preview=0.3)


def test_a_straight_roads_every_instant_design_refuses_a_curved_road():
    design = design_filter("lccbf", Params(), 0.05, U_MAX, instants=8)
    with pytest.raises(ValueError, match="no preview="):
        design.apply(np.zeros(3), 0.0, 0.0, curve_jump())


def test_a_preview_longer_than_the_road_an_episode_drives_is_refused():
    with pytest.raises(ValueError, match="longer than the road an episode drives"):
        preview.check_preview_road("LCCBFFilter", 9.0, 10.0, 70.0)
    preview.check_preview_road("LCCBFFilter", 7.0, 10.0, 70.0)


def test_a_state_whose_present_barrier_is_below_its_margin_is_still_served():
    """The present curvature's condition is dropped where it leaves no command (it is not in
    the theorem): a state of the theorem's set right at the jump, whose barrier at the present
    curvature is negative, is not singular."""
    design = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=0.3
    )
    x, s = np.array([-0.33258537648105446, 0.031542435436597904, 0.21097429174202076]), 9.99
    rd, p = curve_jump(), design.params
    assert barriers.lccbf_value((x[0], x[1], x[2] - p.l * curvature(rd, s)), p) < 0.0
    assert not design.apply(x, 1.0, s, rd)[1].singular


def test_a_cars_command_does_not_depend_on_the_other_cars_roads():
    design = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=0.3
    )
    arcs, gentle, jumpy = [0, 10, 10.1, 70.1, 70.2], [0, 0, 0.001, 0.001, 0], [0, 0, 0.01, 0.01, 0]
    x, s = np.array([0.0797, 0.0624, 0.0691]), 14.08
    alone = design.apply(x, 1.0, s, Road(arcs, gentle))[1].u
    beside = design.apply(np.stack([x, x]), np.ones(2), np.full(2, s), Road(arcs, [gentle, jumpy]))
    assert beside[1].u[0] == alone
    assert beside[1].u[1] == design.apply(x, 1.0, s, Road(arcs, jumpy))[1].u


@pytest.mark.parametrize(
    ("state", "s", "rd", "match"),
    [
        (np.zeros(3), np.nan, curve_jump(), "must be finite"),
        (np.zeros(3), 0.0, Road([0.0, 10.0], [[0.0, 0.01], [0.0, 0.0]]), "one state takes"),
        (np.zeros((3, 3)), np.zeros(2), curve_jump(), "a batch of 3 states"),
        (
            np.zeros((2, 3)),
            np.zeros(2),
            Road([0.0, 10.0], [[0.0, 0.01]] * 3),
            "a batch road of 3 row",
        ),
    ],
)
def test_a_road_or_arc_length_that_does_not_fit_the_states_is_refused(state, s, rd, match):
    design = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=0.3
    )
    with pytest.raises(ValueError, match=match):
        design.apply(state, np.zeros(len(state)) if state.ndim == 2 else 0.0, s, rd)
    one = design.apply(np.zeros(3), 0.0, np.array([10.0]), curve_jump())  # s of one entry
    assert one == design.apply(np.zeros(3), 0.0, 10.0, curve_jump())


def test_a_design_made_by_hand_is_checked_as_design_filter_checks_it():
    made = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=0.3
    )
    with pytest.raises(ValueError, match="feedforward='none' is the one-step filter's"):
        dataclasses.replace(made, feedforward="none")
    with pytest.raises(ValueError, match=r"FilterDesign: preview=0\.0"):
        dataclasses.replace(made, preview=0.0)


def test_margins_that_leave_no_state_are_refused_where_the_design_is_made_and_on_the_road():
    """design_filter knows the road's sharpest curvature; a Cell (and a wrapper) the road."""
    with pytest.raises(ValueError, match=r"curvature up to 0\.05 1/m, changing at up to 0 1/m"):
        design_filter("lccbf", Params(), 0.05, U_MAX, road_curvature=0.05, instants=4, preview=0.3)
    design_filter("lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=1e-9)
    with pytest.raises(ValueError, match=r"Cell: .* changing at up to 0.1 1/m\^2, leaves no state"):
        Cell(filter="lccbf", road="curve-jump", dt=0.05, instants=25, preview=1e-6)


def test_one_arc_length_serves_a_whole_batch_as_the_one_step_filter_takes_it():
    design = design_filter(
        "lccbf", Params(), 0.05, U_MAX, road_curvature=0.01, instants=25, preview=0.3
    )
    x = road_states(Params(), 3, 9, curve_jump())
    one = design.apply(x, np.ones(3), 9.5, curve_jump())[1].u
    each = design.apply(x, np.ones(3), np.full(3, 9.5), curve_jump())[1].u
    np.testing.assert_array_equal(one, each)
    with pytest.raises(ValueError, match="s='a'"):
        design.apply(x[0], 1.0, "a", curve_jump())


@settings(max_examples=9, deadline=None)
@given(
    option=st.sampled_from(["steer_rate_max", "disturbance_bound", "issf_epsilon"]),
    dt=st.sampled_from([0.01, 0.05]),
    seed=st.integers(0, 2**16),
    pattern=st.sampled_from(["lock", "bang-bang", "random"]),
)
def test_the_preview_theorem_holds_beside_the_rate_gust_and_issf_options(option, dt, seed, pattern):
    """Each option only adds to the preview filter's conditions (a narrower box; both ends of
    the disturbance, whose minimum over it bounds the undisturbed value by concavity; a raised
    floor), so on the road's car, which has no gust or rate limit there, the theorem holds while
    feasible: h and the previewed barrier >= 0 at 32 instants of every hold."""
    values = {"steer_rate_max": 2.0, "disturbance_bound": 0.05, "issf_epsilon": 0.1}
    kwargs = {option: values[option]}
    worst_b, worst_h, singular = episodes_from_own_set(JUMPY, dt, 0.3, seed, pattern, **kwargs)
    if singular == 0:
        assert worst_b >= -1e-12 and worst_h >= -1e-12
