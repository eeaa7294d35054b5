"""The every-instant filter of a lagged linear car (the tyre model): the box maximum against a
grid, the margins against exact trajectories, the command against brute force over u, the
theorem as a property on the filter's own linear model, and what the design refuses."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lanekeep_env.core.linalg import discretise
from lanekeep_env.core.params import Params
from lanekeep_env.model import hold_bounds_linear, tyre_instants, tyre_lane, vehicle
from lanekeep_env.model.design import LongPeriodWarning, design_filter
from lanekeep_env.model.design_json import from_json, to_json
from lanekeep_env.model.hold_bounds_linear import largest_on_box

P = Params(V=20.0)
TYRES = vehicle.TYRES["dry"]


def own_set(n, seed, p=P, tyres=TYRES):
    """``n`` states ``(y_R, psi, e, v, r)`` of the tyre LCCBF's set, the chassis steady."""
    rng = np.random.default_rng(seed)
    box = tyre_lane.sampling_box(p, tyres, 1.0)
    drawn = rng.uniform(-box, box, (40 * n, 3))
    inside = tyre_lane.in_own_set("lccbf", drawn, p, tyres, 1.0)
    return tyre_lane.with_steady_chassis(drawn[inside][:n], p, tyres)


def design(dt=0.05, count=25, barrier="lccbf", **options):
    return design_filter(barrier, P, dt, 1.0, tyres="dry", instants=count, **options)


def trajectory(f, z, u, d, E, times):
    """The linear model's exact states at ``times`` after an update, ``u`` and ``d`` held:
    ``(len(times), N, n)``."""
    inputs = np.column_stack([f.N, E])
    out = []
    for t in times:
        Phi, Gamma = discretise(f.M, inputs, float(t))
        out.append(z @ Phi.T + np.outer(u, Gamma[:, 0]) + np.outer(d, Gamma[:, 1]))
    return np.stack(out)


def test_the_largest_size_on_the_box_is_the_grids_and_no_more():
    rng = np.random.default_rng(0)
    Q = rng.normal(size=(6, 2, 2))
    Q = (Q + Q.swapaxes(1, 2)) / 2.0
    l, c = rng.normal(size=(3, 6, 2)), rng.normal(size=(3, 6))
    u_max, D = 1.3, 0.4
    u, d = np.meshgrid(np.linspace(-u_max, u_max, 801), np.linspace(-D, D, 801), indexing="ij")
    v = np.stack([u.ravel(), d.ravel()], axis=-1)
    grid = np.einsum("mi,kij,mj->km", v, Q, v)[None] + np.einsum("nki,mi->nkm", l, v)
    on_grid = np.abs(grid + c[..., None]).max(axis=-1)
    largest = largest_on_box(Q, l, c, u_max, D)
    assert np.all(largest >= on_grid - 1e-12)  # never below a point of the box
    assert np.all(largest <= on_grid + 1e-4)  # and attained: the grid comes within its spacing
    segment = largest_on_box(Q, l, c, u_max, 0.0)  # no disturbance: a segment in u
    line = np.linspace(-u_max, u_max, 4001)
    values = Q[:, 0, 0, None] * line**2 + l[..., 0, None] * line + c[..., None]
    np.testing.assert_allclose(segment, np.abs(values).max(axis=-1), rtol=1e-6)


@pytest.mark.parametrize(
    ("dt", "count", "bound"), [(0.01, 4, 0.0), (0.05, 25, 0.0), (0.1, 10, 0.2)]
)
def test_the_margins_bound_every_trajectory_between_the_instants(dt, count, bound):
    """Between two instants B lies at most eps_j below its chord; between the update and the
    first instant above its Taylor bound: on exact trajectories of random held (u, d)."""
    made = design(dt, count, disturbance_bound=bound).linear_instants
    f, rng = made.own, np.random.default_rng(1)
    z = own_set(60, 2)
    u, d = rng.uniform(-1.0, 1.0, len(z)), rng.uniform(-bound, bound, len(z))
    delta, fine = dt / count, 16
    for index, terms in enumerate(made.barriers):
        margins = made.margins(terms, z)

        def value(x, terms=terms):
            return np.einsum("...a,ab,...b->...", x, terms.H, x) + x @ terms.g + terms.c

        for j in range(count):
            times = delta * (j + np.arange(fine + 1) / fine)
            along = value(trajectory(f, z, u, d, made.disturbance, times))
            if j == 0:  # the Taylor bound from the update
                gradient = 2.0 * z @ terms.H + terms.g
                rate = np.einsum("na,na->n", gradient, z @ f.M.T + np.outer(u, f.N))
                rate += gradient @ made.disturbance * d
                curvature = 2.0 * margins.taylor / delta**2
                bound_of = along[0] + times[:, None] * rate - curvature * times[:, None] ** 2 / 2
                assert np.all(along >= bound_of - 1e-12), index
            else:  # below its chord by at most its margin, which both its ends keep
                share = np.arange(fine + 1)[:, None] / fine
                chord = (1 - share) * along[0] + share * along[-1]
                margin = margins.chord[:, j - 1]
                assert np.all(along >= chord - margin[None] - 1e-12), (index, j)
                assert np.all(margins.floors[:, j - 1] >= margin)  # at tau_j
                assert np.all(margins.floors[:, j] >= margin)  # at tau_(j+1)


def written_out_buffer(bound):
    """The LCCBF's buffer on the lateral velocity, ``2 xi D sqrt(d X_yy)``: ``E`` is ``y_R``'s
    unit vector, so ``E^T X E`` is ``X``'s first entry."""
    lane = tyre_lane.lane_cbf_of(P, TYRES, 1.0)
    return 2.0 * P.xi * bound * np.sqrt(lane.level * -lane.barrier.Q[0, 0])


@pytest.mark.parametrize(
    "options",
    [
        {"steer_rate_max": 1.5},
        {"issf_epsilon": 0.05, "issf_lambda": 20.0},
        {"disturbance_bound": 0.2},
    ],
    ids=["rate box", "ISSf term", "bound and buffer"],
)
def test_the_command_is_the_nearest_one_meeting_every_condition(options):
    """Brute force: a dense grid of u, each condition of the module evaluated on exact states;
    half the states a hair inside the own barrier's boundary, where the first interval's
    condition is the one that binds. With the ISSf term, the own floor rises by the term of
    `issf`'s docstring, written out here; with a bound, every condition is asked at both ends
    of the disturbance, and the own floor rises by the buffer, written out here too."""
    made = design(0.05, 10, **options).linear_instants
    rate = options.get("steer_rate_max", np.inf)
    epsilon, lam = options.get("issf_epsilon"), options.get("issf_lambda", 0.0)
    bound = options.get("disturbance_bound", 0.0)
    buffer = written_out_buffer(bound)
    assert made.buffer == pytest.approx(buffer, rel=1e-12) and (buffer > 0) == (bound > 0)
    f, z = made.own, own_set(40, 3)
    reach = np.sqrt(-f.c / np.einsum("na,ab,nb->n", z, f.H, z))  # B(t z) = c + t^2 z'Hz, g = 0
    z = np.concatenate([z, z[:20] * (reach[:20] * (1.0 - 1e-4))[:, None]])
    u_d = np.random.default_rng(4).uniform(-1.5, 1.5, len(z))
    _, out = made.apply(z, u_d)
    grid = np.linspace(-1.0, 1.0, 4001)
    times = f.dt * np.arange(1, made.count + 1) / made.count
    b_now = f.value(z)
    served = np.flatnonzero(~out.singular)
    assert len(served) >= 20  # the filter serves most of these states: the test can tell
    if bound:  # and some below the buffer, whose floor rises towards it and does not jump
        assert np.sum(b_now[served] < buffer) >= 5
    for i in served:
        ok = np.abs(grid - z[i, 2]) <= P.xi * rate  # the rate box
        for index, terms in enumerate(made.barriers):
            m = made.margins(terms, z[i : i + 1])
            floors = m.floors[0]
            if index == 0:  # the own barrier's floor decays towards its margin and buffer
                decay = np.exp(-f.gamma * times)
                floors = floors + np.maximum(buffer + decay * (b_now[i] - floors - buffer), 0.0)
                if epsilon is not None:  # (1 - e^(-gamma tau)) / gamma (dB/dz . E)^2 / eps(B)
                    slope = (2.0 * z[i] @ f.H + f.g) @ made.disturbance
                    held = (1.0 - np.exp(-f.gamma * times)) / f.gamma
                    floors = floors + held * slope**2 / (epsilon * np.exp(lam * b_now[i]))
            for d in {bound, -bound}:  # a gust held over the hold, at either end of its bound
                states = trajectory(
                    f,
                    np.repeat(z[i : i + 1], len(grid), 0),
                    grid,
                    d + 0 * grid,
                    made.disturbance,
                    times,
                )
                values = np.einsum("kma,ab,kmb->km", states, terms.H, states) + states @ terms.g
                ok &= np.all(values + terms.c >= floors[:, None] - 1e-12, axis=0)
            gradient = 2.0 * z[i] @ terms.H + terms.g
            worst_gust = abs(gradient @ made.disturbance) * bound
            first = terms_value(z[i], terms) + times[0] * (
                gradient @ f.M @ z[i] + (gradient @ f.N) * grid - worst_gust
            )
            ok &= first - m.taylor[0] >= -1e-12
        assert ok.any()
        kept = grid[ok]
        u_sat = np.clip(u_d[i], -1.0, 1.0)
        expected = np.clip(u_sat, kept.min(), kept.max())
        assert abs(out.u[i] - expected) <= 2.0 / 4000 + 1e-9, i


def terms_value(z, terms):
    return z @ terms.H @ z + terms.g @ z + terms.c


@settings(max_examples=12, deadline=None)
@given(
    dt=st.sampled_from([0.01, 0.05]),
    barrier=st.sampled_from(["lccbf", "bscbf"]),
    bound=st.sampled_from([0.0, 0.1, 0.3]),
    rate=st.sampled_from([None, 2.0]),
    seed=st.integers(0, 10**6),
)
def test_theorem_both_barriers_stay_nonnegative_at_every_instant_while_feasible(
    dt, barrier, bound, rate, seed
):
    """From states of the filter's set, on its own linear model, under adversarial commands
    and a disturbance within the bound held over each hold: B >= 0 and h >= 0 at 16 instants
    of every hold of an episode until its first singular update."""
    count = max(1, round(dt / 0.002))
    made = design(dt, count, barrier, disturbance_bound=bound, steer_rate_max=rate)
    f, rng = made.linear_instants.own, np.random.default_rng(seed)
    z = own_set(12, seed)
    z = z[(f.value(z) >= 0.0)]  # the BSCBF's set differs from LCCBF's: its own barrier >= 0
    if len(z) == 0:
        return
    lane = made.linear_instants.lane
    worst, covered = np.inf, np.ones(len(z), dtype=bool)  # feasible at every update so far
    for k in range(round(1.0 / dt)):
        u_d = 1.5 * np.where(rng.random(len(z)) < 0.5, 1.0, -1.0) * (-1) ** (k // 20)
        _, out = made.apply(z, u_d)
        covered &= ~out.singular
        if rate is not None:
            assert np.all(np.abs(out.u - z[:, 2])[covered] <= P.xi * rate)
        d = rng.choice([-bound, bound], len(z))
        states = trajectory(
            f, z, out.u, d, made.linear_instants.disturbance, dt * np.arange(1, 17) / 16
        )
        kept = states[:, covered].reshape(-1, 5)
        worst = min(worst, float(np.min(lane.value(kept), initial=np.inf)))
        worst = min(worst, float(np.min(f.value(kept), initial=np.inf)))
        z = states[-1]
    assert covered.mean() >= 0.5  # most episodes feasible throughout: the test can tell
    assert worst >= -1e-9


def test_the_one_step_tyre_filter_dips_inside_the_hold_where_this_one_does_not():
    """At dt = 0.2 s under full lock both ways, from the same states: the one-step filter's
    barrier falls below 0 between updates; the every-instant one's does not while feasible."""
    z0 = own_set(200, 5)
    with pytest.warns(LongPeriodWarning):
        one_step = design_filter("lccbf", P, 0.2, 1.0, tyres="dry")
    every = design(0.2, 100)
    for made, dips in ((one_step, True), (every, False)):
        f, z, worst = made.linear, z0, np.inf
        covered = np.ones(len(z), dtype=bool)
        for k in range(10):
            _, out = made.apply(z, np.full(len(z), 1.5 * (-1) ** k))
            covered &= ~out.singular
            states = trajectory(f, z, out.u, 0 * out.u, np.zeros(5), 0.2 * np.arange(1, 33) / 32)
            kept = states[:, covered].reshape(-1, 5)
            worst = min(worst, float(np.min(f.value(kept), initial=np.inf)))
            z = states[-1]
        assert (worst < -1e-6) == dips, worst
        assert covered.mean() > 0.5


def test_the_design_takes_what_it_proves_and_refuses_the_rest():
    made = design(0.05, 25, disturbance_bound=0.2, steer_rate_max=1.0)
    assert made.linear_instants is not None and made.linear_instants.bound == 0.2
    assert from_json(to_json(made)) == made
    robust = design(0.05, 25, "bscbf", issf_epsilon=0.1, disturbance_channel="yaw_rate")
    assert robust.linear_instants is not None and robust.linear_instants.robust == robust.issf
    _, inputs = vehicle.continuous_model(P, TYRES, "yaw_rate")  # the term's channel, no bound
    assert np.array_equal(robust.linear_instants.disturbance, inputs[:, 1])
    assert robust.linear_instants.bound == 0.0 and from_json(to_json(robust)) == robust
    assert design_filter("lccbf", P, 0.05, 1.0, tyres="dry").linear_instants is None
    only = r"not rate_invariant=True: it is built on model \(3\) only$"
    with pytest.raises(ValueError, match=r"on the tyre model takes .*" + only):
        design(0.05, 25, rate_invariant=True, steer_rate_max=1.0)
    with pytest.raises(ValueError, match="give one or the other"):
        design(0.05, 25, issf_epsilon=0.1, disturbance_bound=0.2)
    with pytest.raises(ValueError, match="does not take sampled=False"):
        design_filter("lccbf", P, 0.05, 1.0, tyres="dry", instants=25, sampled=False)
    with pytest.raises(ValueError, match="cbf is designed on model \\(3\\) only"):
        design(0.05, 25, "hocbf")
    for options in ({"count": 1}, {"count": 25, "disturbance_bound": 10.0}):
        with pytest.raises(ValueError, match="no command even at the lane's centre"):
            design(0.05, **options)
    with pytest.raises(TypeError, match="rate_invariant=1: must be a bool"):
        design(0.05, 25, steer_rate_max=1.0, rate_invariant=1)


def test_the_balanced_coordinates_shrink_the_norms_the_margins_read():
    M = design().linear_instants.own.M
    scale = hold_bounds_linear.balancing(M)
    balanced = M * scale[None, :] / scale[:, None]
    assert np.linalg.norm(balanced, 2) < 0.3 * np.linalg.norm(M, 2)
    np.testing.assert_allclose(np.linalg.eigvals(balanced).real.sum(), np.trace(M))


@pytest.mark.parametrize(("dt", "count", "bound"), [(0.05, 10, 0.0), (0.2, 40, 0.3)])
def test_the_curvature_bound_covers_b_second_derivative_inside_each_interval(dt, count, bound):
    """``C_j`` (read back from the margins) against ``B''`` in closed form, ``2 z'^T H z' +
    (2 H z + g)^T M z'``, at 16 times inside each interval, for a grid of held ``(u, d)``; and
    ``T`` against the third derivative's closed form at those times."""
    made = design(dt, count, disturbance_bound=bound).linear_instants
    f, z = made.own, own_set(30, 6)
    delta = dt / count
    inputs = np.column_stack([f.N, made.disturbance])
    for index, terms in enumerate(made.barriers):
        margins = made.margins(terms, z)
        C = np.column_stack([margins.taylor * 2 / delta**2, margins.chord * 8 / delta**2])
        third = hold_bounds_linear.third_derivative_bound(made.third, index, z, dt)
        for u in np.linspace(-1.0, 1.0, 11):
            for d in (-bound, 0.0, bound):
                w = z @ f.M.T + inputs @ np.array([u, d])
                for j in range(count):
                    times = delta * (j + np.arange(17) / 16)
                    states = trajectory(
                        f, z, np.full(len(z), u), np.full(len(z), d), made.disturbance, times
                    )
                    for t, x in zip(times, states, strict=True):
                        rate = w @ discretise(f.M, f.N[:, None], float(t))[0].T  # e^(M t) w
                        gradient = 2.0 * x @ terms.H + terms.g
                        second = 2.0 * np.einsum("na,ab,nb->n", rate, terms.H, rate)
                        second += np.einsum("na,na->n", gradient, rate @ f.M.T)
                        assert np.all(np.abs(second) <= C[:, j] + 1e-9), (index, j, u, d)
                        cubic = 6.0 * np.einsum("na,ab,nb->n", rate, terms.H @ f.M, rate)
                        cubic += np.einsum("na,na->n", gradient, rate @ (f.M @ f.M).T)
                        assert np.all(np.abs(cubic) <= third + 1e-9)


def test_one_state_and_a_batch_agree_to_round_off():
    """One state ``(5,)`` takes the batch's code as a batch of one; numpy's matrix products
    then sum in another order, so the two agree to round-off, with the same flags."""
    made = design(0.05, 25, disturbance_bound=0.1, steer_rate_max=2.0)
    z = own_set(100, 8)
    u_d = np.random.default_rng(9).uniform(-1.5, 1.5, len(z))
    h, out = made.apply(z, u_d)
    for i in range(len(z)):
        h_one, one = made.apply(z[i], float(u_d[i]))
        assert isinstance(h_one, float) and isinstance(one.u, float)
        assert abs(h_one - h[i]) <= 1e-14 and abs(one.u - out.u[i]) <= 1e-13
        assert (one.active, one.singular) == (out.active[i], out.singular[i])


@pytest.mark.filterwarnings("error")
def test_a_tuned_issf_term_far_outside_its_set_is_singular_without_a_warning():
    """Far outside the set ``eps(B) = eps_0 exp(lam B)`` underflows to 0: the floor is then
    infinite and the state singular, with no numpy warning (on model (3) too)."""
    tyre = design(0.01, 5, issf_epsilon=0.3, issf_lambda=1000.0)
    _, out = tyre.apply(np.array([1.5, 0.0, 0.0, 0.0, 0.0]), 0.0)
    assert out.singular
    kinematic = design_filter("lccbf", P, 0.01, 1.0, instants=5, issf_epsilon=0.1, issf_lambda=1e3)
    _, out = kinematic.apply(np.array([3.0, 0.2, 0.1]), 0.0)
    assert out.singular


@pytest.mark.parametrize(("channel", "bound"), [("lateral_velocity", 0.3), ("yaw_rate", 0.05)])
def test_the_buffer_keeps_the_lane_barrier_from_falling_at_its_edge(channel, bound):
    """The lemma behind `tyre_instants.lccbf_buffer`: on the lane's boundary ``h = 0``, with
    the LCCBF's barrier at least ``c_D``, ``dh/dt >= 0`` under every disturbance within the
    bound, whatever the steering and the chassis; and ``c_D`` is attained (Cauchy-Schwarz's
    equality case), so the lemma's bound ``(h_lc - h) / xi - |dh/dx . E| D`` takes no
    smaller buffer (concavity's slack may leave ``dh/dt`` itself above it). On either
    channel."""
    options = {"disturbance_bound": bound, "disturbance_channel": channel}
    made = design(0.05, 25, **options).linear_instants
    X, level = -made.lane.Q, made.lane.d
    rng = np.random.default_rng(11)
    z = rng.normal(size=(200_000, 5))
    chassis = list(tyre_lane.CHASSIS)
    z[:, chassis] *= np.sqrt(level / np.einsum("na,ab,nb->n", z, X, z))[:, None]  # on h = 0
    H = made.own.H  # the steering that raises the LCCBF's barrier most, B concave in it:
    best = -(z @ H[2] - z[:, 2] * H[2, 2]) / H[2, 2]
    z[:, 2] = np.where(  # the steering anywhere in its box, or near that best one
        np.arange(len(z)) % 2,
        rng.uniform(-1.0, 1.0, len(z)),
        np.clip(best + rng.normal(0.0, 0.05, len(z)), -1.0, 1.0),
    )
    np.testing.assert_allclose(made.lane.value(z), 0.0, atol=1e-12)
    slope = -2.0 * z @ X  # dh/dz; X is zero on the steering's row and column
    worst = (
        np.einsum("na,na->n", slope, z @ made.own.M.T) - np.abs(slope @ made.disturbance) * bound
    )
    above = made.own.value(z) >= made.buffer
    assert 1000 < above.sum() < len(z)  # the lemma's states, and not all of them
    assert np.all(worst[above] >= -1e-12)
    E = made.disturbance
    peak = np.sqrt(level / (E @ X @ E)) * E  # where |dh/dz . E| is largest on h = 0
    assert abs(2.0 * peak @ X @ E) * P.xi * bound == pytest.approx(made.buffer, rel=1e-12)


@pytest.mark.parametrize(
    ("dt", "count", "bound", "advice"),
    [
        (0.01, 5, 0.71, "no number of instants can help.*give a shorter dt or a smaller bound"),
        (0.01, 50, 0.71, "no number of instants can help"),
        (0.01, 5, 0.70, "no number of instants can help"),  # each end of d alone has commands
        (0.05, 2, 0.3, "give more instants, a shorter dt or a smaller bound$"),
        (
            1.0,
            1024,
            0.26,
            "with the buffer c_D = 0.0256 .d = 0.0709., leave none; give a shorter "
            "dt or a smaller bound$",
        ),  # no more instants than the most
        (
            0.05,
            1,
            0.0,
            "the margins between the instants leave none; give more instants or a shorter dt$",
        ),
    ],
)
def test_a_refusal_says_what_can_help(dt, count, bound, advice):
    """Where the hold's end has no command even without the margins (which more instants
    shrink), the refusal says no number of instants can help (at 0.70 m/s because the two
    ends of the disturbance leave disjoint commands); where the margins are what is left,
    more instants (below the most) or a shorter hold; a smaller bound only where one was
    given. At 0.69 m/s the design is served at 5 instants."""
    with pytest.raises(ValueError, match=advice) as refused:
        design(dt, count, disturbance_bound=bound)
    assert ("smaller bound" in str(refused.value)) == (bound > 0)
    if "no number" in advice:  # the necessary condition is what fails, at either count
        assert design(0.01, 5, disturbance_bound=0.69).linear_instants.count == 5


def test_a_bound_whose_buffer_leaves_no_state_is_refused_and_bscbf_has_none():
    """At 1 m/s the buffer exceeds ``d``: the design is refused, naming it. BSCBF's barrier is
    not the lane's one lag ahead, and the lemma is LCCBF's: it takes no buffer."""
    beyond = r"c_D = 0.0986 reaches d = 0.0709, the barrier's largest value, and leaves no state"
    beyond += " at any number of instants or hold"
    with pytest.raises(ValueError, match=beyond + "; give a smaller bound, or issf_epsilon=") as no:
        design(0.01, 5, disturbance_bound=1.0)  # no number of instants would help
    assert isinstance(no.value, tyre_instants.UnservedError)  # and it keeps c_D and d to record
    assert str(no.value).startswith("lccbf on the tyre model: instants=5 at dt=0.01")
    assert (round(no.value.buffer, 4), round(no.value.level, 4)) == (0.0986, 0.0709)
    assert design(0.05, 25, "bscbf", disturbance_bound=0.5).linear_instants.buffer == 0.0
    made = design(0.05, 25, disturbance_bound=0.2).linear_instants
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=f"buffer={bad}: must be finite and >= 0"):
            dataclasses.replace(made, buffer=bad)
