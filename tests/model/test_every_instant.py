"""The every-instant filter: its quadratic forms, its bound on B'', its interval against brute
force, and its guarantee (B >= 0 and h >= 0 between the updates) as a property of episodes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, every_instant, gusts, hold_bounds, lane, safety
from lanekeep_env.model.design import LongPeriodWarning, design_filter
from tests.reference import command_pattern

U_MAX = 1.0
NAMES = ("cbf", "lccbf", "bscbf")  # HOCBF's is not a valid CBF under the limit: singular
GRID = np.linspace(-U_MAX, U_MAX, 40001)


def model_of(name: str, gamma: float = 1.0) -> Params:
    return Params(xi=0.0, gamma=gamma) if name == "cbf" else Params(gamma=gamma)


def states_of_the_filter(
    name: str, dt: float, count: int, n: int, seed: int, gamma: float = 1.0
) -> np.ndarray:
    """States of S_lc ∩ S~ where both barriers clear their margins: the filter's own set."""
    p, value = model_of(name, gamma), barriers.BARRIERS[name].value
    held = every_instant.instants(value, p, dt, count, U_MAX)
    x = lane.sample_initial_states("lccbf", n, np.random.default_rng(seed), Params(), U_MAX)
    own = value(x, p) >= held.own_margin
    return x[own & (barriers.lane_cbf(x, p) >= held.lane_margin) & (np.abs(x[:, 2]) <= U_MAX)]


@pytest.mark.parametrize("name", list(barriers.BARRIERS))
def test_quadratic_form_is_the_barrier(name):
    p, value = model_of(name), barriers.BARRIERS[name].value
    form = hold_bounds.quadratic_form(value, p)
    x = np.random.default_rng(0).uniform(-2.0, 2.0, size=(200, 3))
    direct = value(x, p)
    assert np.allclose(np.einsum("ni,ij,nj->n", x, form.Q, x) + x @ form.q + form.d, direct)


@pytest.mark.parametrize("name", list(barriers.BARRIERS))
@pytest.mark.parametrize("dt", [0.01, 0.1, 0.5])
def test_curvature_bound_bounds_the_second_derivative_along_holds(name, dt):
    """Central differences of B along exact holds from the set, at every admissible command."""
    p, value = model_of(name), barriers.BARRIERS[name].value
    bound = hold_bounds.curvature_bound(value, p, dt, U_MAX)
    rng = np.random.default_rng(1)
    x = lane.sample_initial_states("lccbf", 400, rng, Params(), U_MAX)
    x = x[barriers.lane_cbf(x, p) >= 0.0]
    u = rng.choice([-U_MAX, U_MAX, 0.0, 0.5], size=len(x))
    step = 1e-4 * dt
    for t in np.linspace(step, dt - step, 9):
        at = [value(dynamics.step(x, u, p, float(t + k * step)), p) for k in (-1, 0, 1)]
        second = (at[0] - 2.0 * at[1] + at[2]) / (step * step)
        assert np.max(np.abs(second)) <= bound * (1.0 + 1e-6) + 1e-6


SMALL_CAR = Params(l=0.3, l_f=0.1, l_r=0.1, w=0.5, y_max=1.0)  # (l + l_f)^2 + l_r^2 < 2 m^2


def ellipse_points(p: Params, n: int = 20001) -> np.ndarray:
    """Points `(y_R, psi)` of the lane's `h = 0`, by rays from its centre."""
    a, b, c, d = p.lane_cbf_coefficients
    angle = np.linspace(0.0, 2.0 * np.pi, n)
    ray = np.stack([np.cos(angle), np.sin(angle)])
    quadratic = -(c * ray[0] ** 2 + b * ray[0] * ray[1] + a * ray[1] ** 2)
    return (ray * np.sqrt(d / quadratic)).T


@pytest.mark.parametrize("p", [Params(), SMALL_CAR], ids=["Table I", "small car"])
def test_the_hold_box_starts_at_the_ellipses_own_extents(p):
    box = hold_bounds.hold_box(p, 0.0, U_MAX)[0]
    extents = np.max(np.abs(ellipse_points(p)), axis=0)
    np.testing.assert_allclose(box[:2], extents, rtol=1e-6)


@pytest.mark.parametrize("name", ["lccbf", "bscbf"])
def test_curvature_bound_bounds_the_second_derivative_of_a_small_car_on_its_boundary(name):
    """On the ellipse's boundary, at full steering either way, where B'' is largest."""
    p, value, dt = SMALL_CAR, barriers.BARRIERS[name].value, 0.01
    bound = hold_bounds.curvature_bound(value, p, dt, U_MAX)
    edge = ellipse_points(p, 2001)
    worst = 0.0
    for e, u in ((U_MAX, -U_MAX), (-U_MAX, U_MAX), (U_MAX, U_MAX), (0.0, U_MAX)):
        x = np.column_stack([edge, np.full(len(edge), e)])
        step = 1e-5
        at = [
            value(dynamics.step(x, np.full(len(x), u), p, 2 * step + k * step), p)
            for k in (-1, 0, 1)
        ]
        worst = max(worst, float(np.max(np.abs(at[0] - 2.0 * at[1] + at[2]))) / step**2)
    assert 0.3 * bound <= worst <= bound


def test_the_lag_free_model_refuses_a_barrier_that_reads_e():
    with pytest.raises(ValueError, match="reads e"):
        hold_bounds.curvature_bound(barriers.bscbf_value, Params(xi=0.0), 0.1, U_MAX)


def conditions_on_grid(name: str, state: np.ndarray, dt: float, count: int) -> np.ndarray:
    """Which commands of GRID meet every instant's condition, computed by brute force."""
    p, value = model_of(name), barriers.BARRIERS[name].value
    held = every_instant.instants(value, p, dt, count, U_MAX)
    b_now = float(value(state, p))
    ok = np.ones(GRID.size, dtype=bool)
    starts = np.tile(state, (GRID.size, 1))
    for j, t in enumerate(dt * np.arange(1, count + 1) / count):
        x = dynamics.step(starts, GRID, p, float(t))
        floor = held.own_margin + held.decay[j] * (b_now - held.own_margin)
        ok &= (value(x, p) >= floor) & (barriers.lane_cbf(x, p) >= held.lane_margin)
    return ok


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dt", [0.02, 0.2])
def test_the_command_is_the_nearest_one_meeting_every_instant(name, dt):
    p, value, count = model_of(name), barriers.BARRIERS[name].value, 8
    states = states_of_the_filter(name, dt, 64 if dt > 0.1 else count, 200, seed=2)[:40]
    nominal = np.random.default_rng(4).uniform(-1.5, 1.5, size=len(states))
    spacing = GRID[1] - GRID[0]
    for state, u_d in zip(states, nominal, strict=True):
        _, out = every_instant.every_instant_command(value, state, u_d, p, U_MAX, dt, count)
        ok = GRID[conditions_on_grid(name, state, dt, count)]
        assert out.singular == (ok.size == 0)
        if ok.size:
            assert out.u == pytest.approx(ok[np.argmin(np.abs(ok - u_d))], abs=2 * spacing)
            assert out.active == (out.u != np.clip(u_d, -U_MAX, U_MAX))


def test_where_no_command_meets_every_instant_it_sends_the_sampled_filters():
    p, value, dt = Params(), barriers.lccbf_value, 0.05
    state = np.array([1.2, 0.3, 0.8])  # heading out fast at the edge of the lane
    _, out = every_instant.every_instant_command(value, state, 0.0, p, U_MAX, dt, 8)
    assert out.singular
    assert out.u == safety.sampled_filter_command(value, state, 0.0, p, U_MAX, dt)[1].u


@pytest.mark.parametrize("name", NAMES)
def test_a_batch_equals_a_loop_of_single_states(name):
    p, value, dt = model_of(name), barriers.BARRIERS[name].value, 0.05
    states = np.random.default_rng(5).uniform([-1.2, -0.3, -0.8], [1.2, 0.3, 0.8], (50, 3))
    u_d = np.random.default_rng(6).uniform(-1.5, 1.5, 50)
    h, out = every_instant.every_instant_command(value, states, u_d, p, U_MAX, dt, 8)
    for i in range(50):
        one_h, one = every_instant.every_instant_command(value, states[i], u_d[i], p, U_MAX, dt, 8)
        assert isinstance(one.u, float) and isinstance(one.singular, bool)
        assert (one_h, one.u, one.active, one.singular) == (
            h[i],
            out.u[i],
            out.active[i],
            out.singular[i],
        )


def worst_of_episode(
    name: str, dt: float, count: int, x: np.ndarray, commands, gamma: float = 1.0
) -> tuple:
    """`(min B, min h, singular steps)` over 64 instants of every hold of an episode."""
    p = model_of(name, gamma)
    design = design_filter(name, p, dt, U_MAX, instants=count)
    value, worst_b, worst_h, singular = design.method.value, math.inf, math.inf, 0
    for u_d in commands:
        _, out = design.apply(x, u_d)
        singular += int(np.sum(out.singular))
        for t in dt * np.arange(1, 65) / 64:
            inside = dynamics.step(x, out.u, p, float(t))
            worst_b = min(worst_b, float(np.min(value(inside, p))))
            worst_h = min(worst_h, float(np.min(barriers.lane_cbf(inside, p))))
        x = inside
    return worst_b, worst_h, singular


@settings(max_examples=20, deadline=None)
@given(
    name=st.sampled_from(NAMES),
    dt=st.sampled_from([0.01, 0.05, 0.2]),
    count=st.sampled_from([8, 32]),
    seed=st.integers(0, 2**16),
    pattern=st.sampled_from(["lock", "bang-bang", "random"]),
    gamma=st.sampled_from([1.0, 30.0]),
)
def test_theorem_b_and_h_stay_nonnegative_at_every_instant_while_feasible(
    name, dt, count, seed, pattern, gamma
):
    """From the filter's set, under adversarial commands, while no update is singular, the
    filter's barrier and the lane's are >= 0 at 64 instants inside every hold (a large
    gamma lets the filter drive the car to its barrier's margin within the episode)."""
    x = states_of_the_filter(name, dt, count, 60, seed, gamma)
    if not len(x):
        return  # the margin at this period and count leaves no state of the sample
    rng, steps = np.random.default_rng(seed), max(20, round(1.5 / dt))
    commands = command_pattern(pattern, len(x), dt, steps, rng)
    worst_b, worst_h, singular = worst_of_episode(name, dt, count, x, commands, gamma)
    if singular == 0:
        assert worst_b >= -1e-12 and worst_h >= -1e-12


def test_the_sampled_filter_dips_between_updates_where_this_one_does_not():
    """The one-step filter's h_lc dips below 0 inside a hold from a state where this one's
    stays above: the check above can fail."""
    p, dt = Params(), 0.5
    x = states_of_the_filter("lccbf", dt, 128, 400, seed=7)
    commands = [np.where(np.arange(len(x)) % 2 == 0, 1.5, -1.5)] * 12
    with pytest.warns(LongPeriodWarning):
        one_step = design_filter("lccbf", p, dt, U_MAX)
    worst, y = math.inf, x
    for u_d in commands:
        _, out = one_step.apply(y, u_d)
        for t in dt * np.arange(1, 65) / 64:
            inside = dynamics.step(y, out.u, p, float(t))
            worst = min(worst, float(np.min(barriers.lccbf_value(inside, p))))
        y = inside
    assert worst < -1e-6
    worst_b, worst_h, singular = worst_of_episode("lccbf", dt, 128, x, commands)
    assert singular == 0 and worst_b >= 0.0 and worst_h >= 0.0


def gusty_step(x: np.ndarray, u, d, t: float, p: Params, channel: str) -> np.ndarray:
    """Model (3) over `t` with the disturbance `d` held: `dy/dt` or `dpsi/dt` plus `d`."""
    moved = dynamics.step(x, u, p, t)
    if channel == "lateral_velocity":
        moved[:, 0] += d * t
    else:
        moved[:, 0] += d * p.V * t * t / 2.0
        moved[:, 1] += d * t
    return moved


@pytest.mark.parametrize("channel", ["lateral_velocity", "yaw_rate"])
def test_curvature_bound_holds_under_the_disturbance(channel):
    p, value, dt = Params(), barriers.lccbf_value, 0.1
    gust = gusts.Gust(channel, 0.5)
    bound = hold_bounds.curvature_bound(value, p, dt, U_MAX, gust)
    assert bound > hold_bounds.curvature_bound(value, p, dt, U_MAX)
    rng = np.random.default_rng(8)
    x = lane.sample_initial_states("lccbf", 400, rng, p, U_MAX)
    u, d = rng.choice([-U_MAX, U_MAX], len(x)), rng.choice([-0.5, 0.5], len(x))
    step = 1e-5
    for t in np.linspace(step, dt - step, 7):
        at = [value(gusty_step(x, u, d, float(t + k * step), p, channel), p) for k in (-1, 0, 1)]
        assert np.max(np.abs(at[0] - 2.0 * at[1] + at[2])) / step**2 <= bound * (1 + 1e-6)


def gusty_episode(channel: str, bound: float, dt: float, count: int, seed: int) -> tuple:
    """`(min h_lc - c_D, min h, singular steps, states)` over 64 instants of every hold, from
    the robust filter's set, under full lock and gusts within the bound (a new one each 0.5 s,
    of either sign, at 50 to 100 % of the bound)."""
    p, gust = Params(), gusts.Gust(channel, bound)
    held = every_instant.instants(barriers.lccbf_value, p, dt, count, U_MAX, gust)
    x = lane.sample_initial_states("lccbf", 300, np.random.default_rng(seed), p, U_MAX)
    keep = barriers.lccbf_value(x, p) >= held.own_margin + held.buffer
    x = x[keep & (barriers.lane_cbf(x, p) >= held.lane_margin)]
    rng, worst_lc, worst_h, singular = np.random.default_rng(seed), math.inf, math.inf, 0
    u_d = np.where(np.arange(len(x)) % 2 == 0, 1.5, -1.5)
    for k in range(round(3.0 / dt)):
        if k % round(0.5 / dt) == 0:
            d = rng.choice([-bound, bound], len(x)) * rng.uniform(0.5, 1.0, len(x))
        _, out = every_instant.every_instant_command(
            barriers.lccbf_value, x, u_d, p, U_MAX, dt, count, gust
        )
        singular += int(np.sum(out.singular))
        for t in dt * np.arange(1, 65) / 64:
            inside = gusty_step(x, out.u, d, float(t), p, channel)
            worst_lc = min(worst_lc, float(np.min(barriers.lccbf_value(inside, p))))
            worst_h = min(worst_h, float(np.min(barriers.lane_cbf(inside, p))))
        x = inside
    return worst_lc - held.buffer, worst_h, singular, len(x)


@settings(max_examples=8, deadline=None)
@given(
    gust=st.sampled_from(
        [("lateral_velocity", b) for b in (0.05, 0.2, 0.5)]
        + [("yaw_rate", b) for b in (0.02, 0.05, 0.2)]
    ),
    dt=st.sampled_from([0.01, 0.05]),
    seed=st.integers(0, 2**16),
)
def test_theorem_under_gusts_h_lc_stays_above_its_buffer_and_h_above_zero(gust, dt, seed):
    """Under any disturbance within the bound, held over each hold, while feasible: h_lc >=
    c_D and h >= 0 at 64 instants of every hold (and, measured here: never singular)."""
    channel, bound = gust
    above_buffer, worst_h, singular, states = gusty_episode(
        channel, bound, dt, 5 * round(dt / 0.01), seed
    )
    assert states > 0 and singular == 0
    assert above_buffer >= -1e-12 and worst_h >= -1e-12


def test_without_the_disturbance_in_it_the_filter_lets_h_below_zero_or_goes_singular():
    p, dt = Params(), 0.05
    design = design_filter("lccbf", p, dt, U_MAX, instants=25)  # given no bound
    x = lane.sample_initial_states("lccbf", 300, np.random.default_rng(3), p, U_MAX)
    worst, singular = math.inf, 0
    for _ in range(60):
        _, out = design.apply(x, np.full(len(x), 1.5))
        singular += int(np.sum(out.singular))
        for t in dt * np.arange(1, 17) / 16:
            inside = gusty_step(x, out.u, 0.5, float(t), p, "lateral_velocity")
            worst = min(worst, float(np.min(barriers.lane_cbf(inside, p))))
        x = inside
    assert worst < 0.0 or singular > 0
