"""The rate-aware filter's proven invariant set: its sizing checked against independent
sampling, its condition against brute force over u, and the theorem as a property (from the
set, never singular, never out of it, h >= 0 between samples, the motor's limit never binding)."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, every_instant, lane, rate_invariant
from lanekeep_env.model.design import design_filter
from lanekeep_env.model.design_json import from_json, to_json
from tests.model.test_every_instant import U_MAX
from wrappers import vector as vector_filters

COUNT = 5


def the_set(rate: float, dt: float, barrier: str = "lccbf") -> rate_invariant.InvariantSet:
    design = design_filter(
        barrier, Params(), dt, U_MAX, instants=COUNT, steer_rate_max=rate, rate_invariant=True
    )
    return design.invariant_set()


def on_the_edge(s: rate_invariant.InvariantSet, n: int, seed: int) -> np.ndarray:
    """`n` states on the boundary of the set (`z'Xz = c`), where the sizing is tightest."""
    z = s.sample(n, np.random.default_rng(seed))
    return z * np.sqrt(s.level / np.einsum("ni,ij,nj->n", z, s.X, z))[:, None]


@pytest.mark.parametrize("rate", [2.0, 1.0, 0.5])
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_the_backup_command_meets_every_condition_on_the_sets_edge(rate, dt):
    """Sampled, not solved: `K z` within the rate box and the limit, `z` in S_lc ∩ S~ with
    `|e| <= u_max`, the backup's next state in the set, and `B`, `h` above their margins at
    every instant under `K z`, on 4000 states of the boundary."""
    p, s = Params(), the_set(rate, dt)
    z = on_the_edge(s, 4000, 1)
    u = z @ s.K
    assert np.all(np.abs(u - z[:, 2]) <= p.xi * rate) and np.all(np.abs(u) <= U_MAX)
    assert np.all(np.abs(z[:, 2]) <= U_MAX) and np.all(lane.in_init_set("lccbf", z, p))
    after = dynamics.step(z, u, p, dt)
    assert np.all(s.value(tuple(after.T)) >= s.value(tuple(z.T)) - 1e-12)  # h_E does not fall
    held = every_instant.instants(barriers.lccbf_value, p, dt, COUNT, U_MAX)
    b_now = barriers.lccbf_value(tuple(z.T), p)
    for j, t in enumerate(dt * np.arange(1, COUNT + 1) / COUNT):
        x = tuple(dynamics.step(z, u, p, float(t)).T)
        own_floor = held.own_margin + held.decay[j] * (b_now - held.own_margin)
        assert np.all(barriers.lccbf_value(x, p) >= own_floor)
        assert np.all(barriers.lane_cbf(x, p) >= held.lane_margin)


def test_the_backup_contracts_the_set_as_its_eigenvalue_says():
    p, dt = Params(), 0.01
    s = the_set(1.0, dt)
    m = dynamics.zoh_coefficients(p, dt)
    Phi = np.array([[1.0, m.y_psi, m.y_e], [0.0, 1.0, m.psi_e], [0.0, 0.0, m.e_e]])
    closed = Phi + np.outer([m.y_u, m.psi_u, m.e_u], s.K)
    gap = np.linalg.eigvalsh(closed.T @ s.X @ closed - s.contraction * s.X)
    assert s.contraction < 1.0 and gap.max() <= 1e-9 * np.abs(s.X).max()


@pytest.mark.parametrize("rate", [1.0, 0.5])
def test_the_sets_condition_is_the_one_brute_force_finds(rate):
    """The filter's commands from states of the set: the nearest to `u_d` among a fine grid of
    `u` that meets the rate box, the limit, `h_E` one hold ahead and B and h at every instant."""
    p, dt = Params(), 0.01
    s = the_set(rate, dt)
    held = every_instant.instants(barriers.lccbf_value, p, dt, COUNT, U_MAX)
    grid = np.linspace(-U_MAX, U_MAX, 20001)
    rng = np.random.default_rng(3)
    for z in s.sample(40, rng):
        u_d = rng.uniform(-1.5, 1.5)
        _, out = every_instant.every_instant_command(
            barriers.lccbf_value, z, u_d, p, U_MAX, dt, COUNT, rate=rate, invariant=s
        )
        ok = np.abs(grid - z[2]) <= p.xi * rate * (1 - 1e-9)
        after = dynamics.step(np.tile(z, (len(grid), 1)), grid, p, dt)
        ok &= s.value(tuple(after.T)) >= held.decay[-1] * s.value(tuple(z))
        b_now = barriers.lccbf_value(tuple(z), p)
        for j, t in enumerate(dt * np.arange(1, COUNT + 1) / COUNT):
            x = tuple(dynamics.step(np.tile(z, (len(grid), 1)), grid, p, float(t)).T)
            own_floor = held.own_margin + held.decay[j] * (b_now - held.own_margin)
            ok &= barriers.lccbf_value(x, p) >= own_floor
            ok &= barriers.lane_cbf(x, p) >= held.lane_margin
        assert not out.singular and ok.any()
        assert out.u == pytest.approx(grid[ok][np.argmin(np.abs(grid[ok] - u_d))], abs=2e-4)


def test_outside_the_set_it_is_singular_exactly_where_the_rate_aware_filter_is():
    """Where the set's condition leaves no command beside the others it is dropped, so the
    option never makes the filter singular; inside the set it is never dropped (above)."""
    p, dt, rate = Params(), 0.01, 0.5
    s = the_set(rate, dt)
    x = lane.sample_initial_states("lccbf", 3000, np.random.default_rng(7), p, U_MAX)
    u_d = np.random.default_rng(8).uniform(-1.5, 1.5, len(x))
    args = (barriers.lccbf_value, x, u_d, p, U_MAX, dt, COUNT)
    _, aware = every_instant.every_instant_command(*args, rate=rate)
    _, kept = every_instant.every_instant_command(*args, rate=rate, invariant=s)
    outside = ~s.contains(x)
    assert outside.mean() > 0.9 and aware.singular.any() and not aware.singular.all()
    np.testing.assert_array_equal(kept.singular, aware.singular)
    changed = kept.u != aware.u  # the set's condition binds somewhere outside the set too
    assert changed[outside & ~aware.singular].any()


def invariant_run(rate: float, dt: float, seed: int, steps: int) -> dict:
    """The rate-invariant LCCBF on the rate-limited vector env from states of its set, under
    full lock either way, bang-bang or random commands: singular updates, the least h_E at the
    updates, the least h at 16 instants of each hold, and the gap to model (3)."""
    n = 48
    venv = gym.make_vec(
        "LaneKeepLag-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        dt=dt,
        steer_rate_max=rate,
        terminate_on_violation=False,
    )
    env = vector_filters.LCCBFFilter(venv, instants=COUNT, steer_rate_max=rate, rate_invariant=True)
    p, s = env.unwrapped.params, env.design.invariant_set()
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"state": s.sample(n, rng)})
    singular, least_in_set, least_h, gap = 0, np.inf, np.inf, 0.0
    for k in range(steps):
        pattern = np.array([1.5, -1.5, 1.5 if (k * dt) % 0.4 < 0.2 else -1.5, 0.0])
        command = np.resize(pattern, n)
        command[3::4] = rng.uniform(-1.5, 1.5, len(command[3::4]))
        before = env.unwrapped.state.copy()
        _, _, _, _, info = env.step(command[:, None])
        after, u = env.unwrapped.state, info["u_filtered"]
        singular += int(info["singular"].sum())
        least_in_set = min(least_in_set, float(s.value(tuple(after.T)).min()))
        gap = max(gap, float(np.abs(after - dynamics.step(before, u, p, dt)).max()))
        for t in dt * np.arange(1, 17) / 16:
            inside = dynamics.step(before, u, p, float(t))
            least_h = min(least_h, float(np.min(barriers.lane_cbf(inside, p))))
    return {"singular": singular, "in_set": least_in_set, "min_h": least_h, "gap": gap}


@settings(max_examples=6, deadline=None)
@given(
    rate=st.sampled_from([0.5, 1.0, 2.0]),
    dt=st.sampled_from([0.01, 0.05]),
    seed=st.integers(0, 2**16),
)
def test_theorem_from_the_set_never_singular_never_out_of_it_h_nonnegative(rate, dt, seed):
    run = invariant_run(rate, dt, seed, round(2.0 / dt))
    assert run["singular"] == 0
    assert run["in_set"] >= 0.0
    assert run["min_h"] >= 0.0
    assert run["gap"] < 1e-12  # the motor's limit never binds: the car is model (3)


def test_the_set_lies_in_s_lc_and_is_what_its_share_says():
    p, s = Params(), the_set(1.0, 0.01)
    z = s.sample(20000, np.random.default_rng(4))
    assert np.all(s.contains(z)) and np.all(lane.in_init_set("lccbf", z, p))
    starts = lane.sample_initial_states("lccbf", 4000, np.random.default_rng(5), p, U_MAX)
    assert 0.02 < np.mean(s.contains(starts)) < 0.2  # small: what is proven, not all served


def test_the_default_design_is_unchanged_and_the_option_round_trips_through_json():
    kwargs = {"instants": COUNT, "steer_rate_max": 1.0}
    plain = design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs)
    assert plain.rate_invariant is False
    kept = design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs, rate_invariant=True)
    assert from_json(to_json(kept)) == kept and from_json(to_json(plain)) == plain
    form = to_json(plain)
    del form["rate_invariant"]  # a form written before the option reads as without it
    assert from_json(form) == plain
    state = np.array([0.3, -0.02, 0.1])
    assert plain.apply(state, 0.4) == design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs).apply(
        state, 0.4
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"rate_invariant": True}, ValueError, "give steer_rate_max="),
        ({"instants": 5, "rate_invariant": True}, ValueError, "give steer_rate_max="),
        ({"instants": 5, "steer_rate_max": 1.0, "rate_invariant": 1}, TypeError, "must be a bool"),
        (
            {
                "instants": 5,
                "steer_rate_max": 1.0,
                "rate_invariant": True,
                "disturbance_bound": 0.1,
            },
            ValueError,
            "not beside disturbance_bound",
        ),
        (
            {"instants": 5, "steer_rate_max": 1.0, "rate_invariant": True, "issf_epsilon": 0.1},
            ValueError,
            "not beside issf_epsilon",
        ),
    ],
)
def test_a_bad_rate_invariant_option_is_refused_by_name(kwargs, error, message):
    with pytest.raises(error, match=message):
        design_filter("lccbf", Params(), 0.01, U_MAX, **kwargs)


def test_a_design_without_a_rate_has_no_invariant_set():
    with pytest.raises(ValueError, match="no steer_rate_max"):
        design_filter("lccbf", Params(), 0.01, U_MAX, instants=5).invariant_set()


def test_rounding_does_not_carry_a_state_on_the_edge_out_of_the_set():
    """Regression: the set's condition had no slack, and a command at its interval's end left
    boundary states 1e-15 outside the set (21 of 188 after one update at full lock)."""
    p, dt, rate = Params(), 0.01, 1.0
    s = the_set(rate, dt)
    inside = on_the_edge(s, 400, 9) * (1.0 - 1e-12)  # a hair inside: in the set, as rounded
    edge = np.vstack([inside, [[-0.4290211466218422, 0.22966046352254205, -0.2605202819856398]]])
    assert np.all(s.contains(edge))
    for u_d in (-1.0, 1.0):
        _, out = every_instant.every_instant_command(
            barriers.lccbf_value,
            edge,
            np.full(len(edge), u_d),
            p,
            U_MAX,
            dt,
            COUNT,
            rate=rate,
            invariant=s,
        )
        after = dynamics.step(edge, out.u, p, dt)
        assert not out.singular.any() and np.all(s.contains(after))


def test_a_numpy_bool_is_stored_as_a_bool_and_written_as_json():
    import json

    from lanekeep_env.model.design import FilterDesign

    for flag in (np.True_, np.False_):
        d = FilterDesign("lccbf", Params(), 0.01, U_MAX, instants=5, rate=1.0, rate_invariant=flag)
        assert type(d.rate_invariant) is bool
        assert from_json(json.loads(json.dumps(to_json(d)))) == d


def test_the_sets_arrays_are_read_only():
    s = the_set(1.0, 0.01)
    with pytest.raises(ValueError, match="read-only"):
        s.X[0, 0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        s.K[0] = 0.0
