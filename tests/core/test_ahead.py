"""Rejection sampling drawn ahead against the loop it replaces: the same states, the generator
left in the same place, the same error."""

from __future__ import annotations

import numpy as np
import pytest

from lanekeep_env.core import ahead
from lanekeep_env.core.params import Params
from lanekeep_env.model import lane, vehicle

P = Params()


def _loop(init_set, n, rng, p, u_max, tyres=None):
    """`lane.sample_initial_states`'s batch loop, written out: the reference."""
    half_widths = lane._sampling_box(init_set, p, u_max, tyres)
    accepted, found, drawn = [], 0, 0
    while found < n:
        if drawn > lane.MAX_DRAWS * n:
            raise lane._empty(init_set, drawn)
        batch = rng.uniform(-1.0, 1.0, size=(4 * (n - found) + 8, 3)) * half_widths
        drawn += len(batch)
        batch = batch[lane._accepted(init_set, batch, p, u_max, tyres)]
        accepted.append(batch)
        found += len(batch)
    return np.concatenate(accepted)[:n]


def _same_state(a, b):
    return repr(a.bit_generator.state) == repr(b.bit_generator.state)


CASES = [
    ("lccbf", 3000, None, P),
    ("hocbf", 2000, None, P),
    ("box", 50, None, P),
    ("lccbf", 2000, "dry", P),  # about 1 % of the box: a long tail of small batches
    ("bscbf", 700, "wet", P),
    ("lccbf", 1, "dry", P),
    ("cbf", 5000, None, Params(y_max=1.2)),
]


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.PCG64DXSM])
@pytest.mark.parametrize(("init_set", "n", "tyres", "p"), CASES)
def test_drawn_ahead_is_the_loop_bit_for_bit(bits, init_set, n, tyres, p):
    tyres = None if tyres is None else vehicle.tyres_of(tyres)
    fast, slow = np.random.Generator(bits(11)), np.random.Generator(bits(11))
    assert ahead.can_draw_ahead(fast)
    got = lane.sample_initial_states(init_set, n, fast, p, 0.5, tyres)
    np.testing.assert_array_equal(got, _loop(init_set, n, slow, p, 0.5, tyres))
    assert _same_state(fast, slow)
    np.testing.assert_array_equal(fast.random(5), slow.random(5))  # later draws, too


@pytest.mark.parametrize("bits", [np.random.MT19937, np.random.Philox, np.random.SFC64])
def test_a_generator_that_cannot_be_put_back_takes_the_loop(bits):
    rng = np.random.Generator(bits(3))
    assert not ahead.can_draw_ahead(rng)
    got = lane.sample_initial_states("lccbf", 500, rng, P, 0.5)
    reference = _loop("lccbf", 500, np.random.Generator(bits(3)), P, 0.5)
    np.testing.assert_array_equal(got, reference)


def test_an_empty_set_raises_the_loops_error_after_as_many_draws():
    def never(candidates):
        return np.zeros(len(candidates), dtype=bool)

    def too_many(drawn):
        return ValueError(f"none in {drawn}") if drawn > 1000 else None

    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="none in 1008"):  # 21 batches of 4 * 10 + 8 = 48
        ahead.draw_ahead(rng, 10, np.ones(3), lambda found: 4 * (10 - found) + 8, never, too_many)


def test_large_draws_come_in_chunks_of_at_most_chunk_max(monkeypatch):
    monkeypatch.setattr(ahead, "CHUNK_MAX", 64)
    sizes = []

    def half(candidates):
        sizes.append(len(candidates))
        return candidates[:, 0] > 0.0

    fast, slow = np.random.default_rng(5), np.random.default_rng(5)
    got = ahead.draw_ahead(fast, 300, np.ones(3), lambda f: 4 * (300 - f) + 8, half, lambda d: None)
    reference, found = [], 0
    while found < 300:
        batch = slow.uniform(-1.0, 1.0, size=(4 * (300 - found) + 8, 3))
        reference.append(batch[batch[:, 0] > 0.0])
        found += len(reference[-1])
    np.testing.assert_array_equal(got, np.concatenate(reference)[:300])
    assert max(sizes) <= 1208 and _same_state(fast, slow)
