"""Many generators drawn from at once, compiled or one by one: the numbers of each one's own."""

import numpy as np
import pytest

from lanekeep_env.core import generators


def seeded(count: int, kind: type = np.random.PCG64) -> list[np.random.Generator]:
    return [np.random.Generator(kind(seed)) for seed in range(count)]


@pytest.mark.parametrize("kind", [np.random.PCG64, np.random.MT19937, np.random.Philox])
def test_compiled_draws_equal_each_generators_own(kind, monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.setattr(generators, "COMPILED_FROM", 1)
    many = generators.Generators(seeded(5, kind))
    assert many._kernel is not None
    rows = np.array([3, 0, 3, 4])  # any order; a generator picked twice draws twice
    drawn = many.random(rows, 7)
    alone = seeded(5, kind)
    expected = [alone[i].random(7) for i in rows.tolist()]
    np.testing.assert_array_equal(drawn, expected)
    assert [g.random() for g in many.rngs] == [g.random() for g in alone]  # left alike


def test_few_or_mixed_generators_are_drawn_one_by_one(monkeypatch):
    assert generators.Generators(seeded(3))._kernel is None  # below COMPILED_FROM
    monkeypatch.setattr(generators, "COMPILED_FROM", 1)
    mixed = generators.Generators(seeded(2) + seeded(2, np.random.MT19937))
    assert mixed._kernel is None  # no one next_double serves both kinds
    expected = [g.random(4) for g in seeded(2) + seeded(2, np.random.MT19937)]
    np.testing.assert_array_equal(mixed.random(np.arange(4), 4), expected)
    assert mixed.random(np.array([], dtype=np.intp), 4).shape == (0, 4)


def test_a_copy_or_a_pickle_reads_its_own_generators(monkeypatch):
    import copy
    import pickle

    pytest.importorskip("numba")
    monkeypatch.setattr(generators, "COMPILED_FROM", 1)
    many = generators.Generators(seeded(3))
    for duplicate in (copy.deepcopy, lambda g: pickle.loads(pickle.dumps(g))):
        twin = duplicate(many)
        assert twin._kernel is not None
        np.testing.assert_array_equal(twin.random(np.arange(3), 5), many.random(np.arange(3), 5))
        assert twin.rngs[0] is not many.rngs[0]


def test_only_numpys_own_bit_generators_are_read_in_compiled_code(monkeypatch):
    class Own(np.random.PCG64):  # a subclass could set its next_double per instance
        pass

    monkeypatch.setattr(generators, "COMPILED_FROM", 1)
    assert generators.Generators([np.random.Generator(Own(0))])._kernel is None
