"""Rejection sampling drawn ahead: a loop's batches, bit for bit, in a few large draws.

A rejection loop that draws a batch of ``size(found)`` candidates, keeps those in its set and
draws again until it has ``n`` spends its time, once few are left, on calls of a handful of
candidates: the dynamic car's sets accept about 1 % of their box, and their tail took 250
batches a draw. The batches are consecutive rows of one stream of the generator, so they can
be drawn and tested ahead, in chunks, and cut into the loop's batches afterwards; the
generator is then put back where the loop leaves it (``bit_generator.advance``, exact for
PCG64, numpy's default; other bit generators take the loop). The states are the loop's, and so
is every later draw.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
CHUNK_MAX = 1 << 20
"""The most candidates drawn ahead at once: 24 MB of rows of three."""


ADVANCING = (np.random.PCG64, np.random.PCG64DXSM)
"""The bit generators put back by ``advance``, one 64-bit output for each uniform double
(Philox's ``advance`` counts blocks of four and drops its buffer: not one of them)."""


def can_draw_ahead(rng: np.random.Generator) -> bool:
    """Whether ``rng``'s bit generator can be put back after drawing ahead (`ADVANCING`)."""
    return type(rng.bit_generator) in ADVANCING


def draw_ahead(
    rng: np.random.Generator,
    n: int,
    scale: Array,
    size: Callable[[int], int],
    accept: Callable[[Array], NDArray[np.bool_]],
    too_many: Callable[[int], Exception | None],
) -> Array:
    """The first ``n`` states that the loop "draw ``size(found)`` rows of
    ``uniform(-1, 1) * scale``, keep those ``accept`` takes" keeps, bit for bit, with ``rng``
    left where that loop leaves it. ``too_many(drawn)``: the error the loop raises before a
    batch, once it has drawn so many (None: go on)."""
    bits = cast(np.random.PCG64, rng.bit_generator)
    start = bits.state  # where the rows kept ahead begin
    width = len(scale)
    rows, taken = np.empty((0, width)), np.empty(0, dtype=bool)
    batches: list[Array] = []
    found = drawn = used = 0  # drawn: rows cut into batches; used: those of them in `rows`
    while found < n:
        error = too_many(drawn)
        if error is not None:
            raise error
        batch = size(found)
        if len(rows) < used + batch:  # draw ahead about what the rest needs, by the rate so far
            rate = max(float(taken[:used].mean()) if used else 1.0, 1e-3)
            ahead = max(used + batch - len(rows), int(1.25 * (n - found) / rate))
            fresh = rng.uniform(-1.0, 1.0, size=(min(ahead, CHUNK_MAX), width)) * scale
            start = _moved(bits, start, used * width)
            rows = np.concatenate([rows[used:], fresh])
            taken = np.concatenate([taken[used:], accept(fresh)])
            used = 0
            continue
        kept = rows[used : used + batch][taken[used : used + batch]]
        batches.append(kept)
        found, drawn, used = found + len(kept), drawn + batch, used + batch
    bits.state = start
    bits.advance(used * width)
    return np.concatenate(batches)[:n]


def _moved(bits: np.random.PCG64, start: Any, outputs: int) -> Any:
    """The bit generator's state ``start`` moved on by ``outputs`` draws, ``bits`` itself left
    where it is."""
    now = bits.state
    bits.state = start
    bits.advance(outputs)
    moved = bits.state
    bits.state = now
    return moved
