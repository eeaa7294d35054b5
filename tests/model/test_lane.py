"""Initial-state sets and the reward."""

import numpy as np
import pytest

from lanekeep_env.core import generators
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, lane


@pytest.mark.parametrize("init_set", lane.INIT_SETS)
def test_samples_lie_in_their_set_and_within_the_steering_limit(init_set, params):
    states = lane.sample_initial_states(init_set, 2000, np.random.default_rng(0), params, 1.0)
    assert states.shape == (2000, 3)
    assert lane.in_init_set(init_set, states, params).all()
    assert (np.abs(states[:, 2]) <= 1.0).all()
    assert (lane.lane_margin(states, params) >= 0).all()


def test_set_membership_is_the_barrier_conditions(params):
    states = np.random.default_rng(1).uniform([-1, -0.3, -1], [1, 0.3, 1], size=(5000, 3))
    h = barriers.lane_cbf(states, params)
    np.testing.assert_array_equal(lane.in_init_set("cbf", states, params), h >= 0)
    np.testing.assert_array_equal(
        lane.in_init_set("lccbf", states, params),
        (h >= 0) & (barriers.lccbf_value(states, params) >= 0),
    )
    np.testing.assert_array_equal(
        lane.in_init_set("bscbf", states, params), barriers.bscbf_value(states, params) >= 0
    )
    np.testing.assert_array_equal(
        lane.in_init_set("hocbf", states, params),
        (h >= 0) & (barriers.hocbf_value(states, params) >= 0),
    )


def test_sampling_covers_the_set(params):
    # Uniform over S_lc ∩ S~: states reach near its boundary, not just a small core.
    states = lane.sample_initial_states("lccbf", 20000, np.random.default_rng(2), params, 1.0)
    assert barriers.lccbf_value(states, params).min() < 1e-3
    assert barriers.lane_cbf(states, params).min() < 1e-3


def test_sampling_is_deterministic_given_the_generator(params):
    a = lane.sample_initial_states("hocbf", 50, np.random.default_rng(7), params, 1.0)
    b = lane.sample_initial_states("hocbf", 50, np.random.default_rng(7), params, 1.0)
    np.testing.assert_array_equal(a, b)


def test_unknown_set_is_rejected(params):
    with pytest.raises(ValueError, match="init_set='S_lc'"):
        lane.in_init_set("S_lc", np.zeros((1, 3)), params)


def test_reward_terms(params):
    center, steer, rate = lane.reward_terms([0.0, 0.0, 0.1], [0.875, 0.0, 0.2], params, 0.01, 1.0)
    assert center == pytest.approx(0.25)
    assert steer == pytest.approx(lane.STEER_WEIGHT * 0.04)
    assert rate == pytest.approx(lane.RATE_WEIGHT * 10.0**2)


def test_margin_sign_and_symmetry(params):
    inside, outside = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]
    assert lane.lane_margin(inside, params) == pytest.approx(params.y_max - params.w / 2)
    assert lane.lane_margin(outside, params) < 0
    state = np.array([0.3, 0.1, 0.0])
    assert lane.lane_margin(state, params) == pytest.approx(lane.lane_margin(-state, params))


def test_narrow_lane_shrinks_the_box_set_to_the_lane():
    p = Params(y_max=1.0)  # the box |y_R| <= 0.5 reaches out of a 2 m lane
    states = lane.sample_initial_states("box", 500, np.random.default_rng(3), p, 1.0)
    assert (lane.lane_margin(states, p) >= 0).all()


def test_the_margin_proofs_condition_holds_at_table_i():
    """docs/curved_roads.md, "The margin property": psi_bar <= psi_star."""
    p = Params()
    ahead, behind = p.l + p.l_f, p.l_r
    psi_bar = np.sqrt(2.0) * (p.y_max - p.w / 2.0) / (ahead + behind)
    psi_star = 2.0 * np.arctan(p.w / (2.0 * max(ahead, behind)))
    assert psi_bar == pytest.approx(0.280, abs=1e-3) and psi_star == pytest.approx(0.490, abs=1e-3)
    assert psi_bar <= psi_star


@pytest.mark.parametrize("margin", [0.0, 0.1, 0.4, 0.8])
def test_with_a_margin_h_nonnegative_keeps_every_corner_that_far_inside(margin):
    """The property itself, with exact trigonometry, on the boundary of the set (where it is
    tightest) and inside it."""
    p = Params()
    narrowed = Params(y_max=p.y_max - margin)
    ahead, behind = p.l + p.l_f, p.l_r
    radius = narrowed.y_max - p.w / 2.0
    angle = np.linspace(0.0, 2.0 * np.pi, 20_001)
    scale = np.concatenate(
        [np.ones_like(angle), np.random.default_rng(1).uniform(0, 1, angle.size)]
    )
    u = radius * scale * np.cos(np.tile(angle, 2))
    v = radius * scale * np.sin(np.tile(angle, 2))
    psi = (u - v) / (ahead + behind)
    y = u - ahead * psi
    h = barriers.lane_cbf(np.stack([y, psi, np.zeros_like(y)], axis=-1), narrowed)
    assert h.min() >= -1e-12  # the disc is the set h >= 0
    for x in (ahead, -behind):
        reach = np.abs(y + x * np.sin(psi)) + p.w / 2.0 * np.cos(psi)
        assert reach.max() <= p.y_max - margin + 1e-12


@pytest.mark.parametrize("compiled_from", [0, generators.COMPILED_FROM])
@pytest.mark.parametrize("init_set", lane.INIT_SETS)
def test_one_state_each_is_what_a_reset_draws_bit_for_bit(init_set, compiled_from, monkeypatch):
    """A vector env's resets test every car's candidates at once (its generators read in
    compiled code or one by one); each car still gets the very state, and leaves its
    generator where, a single env's reset does."""
    if compiled_from == 0:
        pytest.importorskip("numba")
    monkeypatch.setattr(generators, "COMPILED_FROM", compiled_from)
    p = Params(y_max=1.0)  # a narrow lane: the box's corners reach out, some draws fail
    limits = np.linspace(0.05, 1.0, 40)
    alone = [np.random.default_rng(seed) for seed in range(40)]
    batched = generators.Generators([np.random.default_rng(seed) for seed in range(40)])
    assert (batched._kernel is not None) == (compiled_from == 0)
    rows = np.arange(40)
    for _ in range(3):  # three resets in a row: each from where the last left the generator
        expected = [
            lane.sample_initial_states(init_set, 1, rng, p, float(u))[0]
            for rng, u in zip(alone, limits, strict=True)
        ]
        drawn = lane.one_state_each(init_set, batched, rows, p, limits)
        np.testing.assert_array_equal(drawn, expected)
    after = [rng.random() for rng in alone]
    assert [rng.random() for rng in batched.rngs] == after


def test_one_state_each_draws_for_the_rows_asked_only(params):
    batched = generators.Generators([np.random.default_rng(seed) for seed in range(3)])
    untouched = np.random.default_rng(1).random()
    states = lane.one_state_each("lccbf", batched, np.array([0, 2]), params, 0.5)
    assert states.shape == (2, 3) and (np.abs(states[:, 2]) <= 0.5).all()
    assert batched.rngs[1].random() == untouched
    empty = lane.one_state_each("cbf", batched, np.array([], dtype=np.intp), params, 1.0)
    assert empty.shape == (0, 3)


def test_one_state_each_names_a_set_too_small_to_draw_from(monkeypatch):
    p = Params(xi=10.0, V=100.0)  # S_lc ∩ S~ is a sliver: about 1 in 10^6
    monkeypatch.setattr(lane, "MAX_DRAWS", 1000)
    batched = generators.Generators([np.random.default_rng(0)])
    with pytest.raises(ValueError, match="init_set='lccbf': none of 1,000 states drawn"):
        lane.one_state_each("lccbf", batched, np.array([0]), p, 1.0)


def test_the_batched_box_test_decides_the_boundary_as_a_reset_does():
    """Where the box's corner touches the lane's edge, numpy's sine and math's could differ
    in the last bit; there the batched test decides as floats, as a single reset does."""
    p = Params(y_max=1.0)
    psi = np.linspace(-0.05, 0.05, 201)
    offset, half_length, half_width = p.box_extent
    extent = half_length * np.abs(np.sin(psi)) + half_width * np.cos(psi)
    y_edge = p.y_max - extent - offset * np.sin(psi)  # where the corner meets the edge
    nudges = np.array([-1e-12, -1e-15, 0.0, 1e-15, 1e-12])
    candidates = np.array(
        [[y + d, a, 0.01] for y, a in zip(y_edge, psi, strict=True) for d in nudges]
    )
    margins = lane.lane_margin(candidates, p)
    assert (np.abs(margins) <= 1e-9).sum() > 100  # the guarded band is what is tested
    as_floats = [bool(lane.in_init_set("box", tuple(c), p)) for c in candidates.tolist()]
    limits = np.full(len(candidates), 1.0)
    np.testing.assert_array_equal(lane._inside("box", candidates, p, limits), as_floats)
