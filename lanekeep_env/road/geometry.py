"""The centre line near a point of the road, in the frame of its tangent there, by power series.

On one segment the curvature is linear, ``kappa(s0 + u) = k0 + c u``, so the tangent turns by
``phi(u) = k0 u + c u^2 / 2`` and, as complex numbers, the tangent is
``E(u) = exp(i phi(u))`` and the centre line ``F(u) = int_0^u E``. ``E`` solves
``E' = i (k0 + c u) E``, so its Taylor coefficients follow the recurrence
``(n + 1) e_{n+1} = i (k0 e_n + c e_{n-1})`` from ``e_0 = 1``, and ``F``'s are
``e_n / (n + 1)``. No sine or cosine is taken: the quadrature this replaced took 38 a corner.

The series stops when the majorant's terms (the same recurrence on ``|k0|``, ``|c|``) fall
below `SERIES_TOLERANCE` past the point where they halve at each term: the rest of the series
is then below a few times that, relative to ``|E| = 1``, within `MAX_TERMS` (see there for the
pieces it is exact on). Across a breakpoint the curvature is
only continuous, so the way ``[s, s + sigma]`` is cut there and the pieces are chained: each
starts with the tangent the last one ended with.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lanekeep_env.core import ops
from lanekeep_env.road import centerline

SERIES_TOLERANCE = 1e-17
"""Where the series of one piece stops (see the module's doc)."""
MAX_TERMS = 80
"""The most terms of one piece. A corner's piece, up to 5 m at ``|kappa| <= 0.2``, needs about
25. Up to ``|kappa| L`` of about 4 (20 m at the sharpest curvature), the series is exact to
rounding. Beyond that, its terms grow before they fall and the sum loses digits (1e-12 at
``|kappa| L = 10``), and past ``2 |kappa| L = 80`` it is cut short. `curved.foot_point`
keeps its iterate within 20 m for that reason."""
INVERSES = tuple(1.0 / (k + 1) for k in range(MAX_TERMS + 1))
"""``1 / (k + 1)``, read rather than divided in the series' loop."""


def clothoid_piece(k0: Any, c: Any, length: Any) -> tuple[Any, Any, Any, Any]:
    """``(Re E, Im E, Re F, Im F)`` at ``u = length`` of a piece whose curvature starts at
    ``k0`` and changes by ``c`` per metre (see the module's doc); floats, or arrays of one
    shape (each element then takes the terms the slowest needs)."""
    a, b = k0 * length, c * length * length
    size_a, size_b = ops.absolute(a), ops.absolute(b)
    # e_n L^n and e_{n-1} L^{n-1}; E, F; the majorant's terms: floats, or arrays after a term
    term_re: Any = 1.0
    term_im: Any = 0.0
    last_re: Any = 0.0
    last_im: Any = 0.0
    e_re: Any = 1.0
    e_im: Any = 0.0
    f_re: Any = 1.0
    f_im: Any = 0.0
    bound: Any = 1.0
    last_bound: Any = 0.0
    n = 0
    while n < MAX_TERMS:
        inverse = INVERSES[n]
        rise_re, rise_im = a * term_re + b * last_re, a * term_im + b * last_im
        last_re, last_im = term_re, term_im
        term_re, term_im = -rise_im * inverse, rise_re * inverse  # times i / (n + 1)
        bound, last_bound = (size_a * bound + size_b * last_bound) * inverse, bound
        n += 1
        e_re, e_im = e_re + term_re, e_im + term_im
        f_re, f_im = f_re + term_re * INVERSES[n], f_im + term_im * INVERSES[n]
        going = (bound + last_bound >= SERIES_TOLERANCE) | (n + 1 <= 2.0 * (size_a + size_b))
        if not ops.any_true(going):
            break
    return e_re, e_im, f_re * length, f_im * length


def centre_line(
    grid: np.ndarray, table: np.ndarray, s: Any, sigma: Any
) -> tuple[Any, Any, Any, Any]:
    """``(x, y, cos phi, sin phi)``: the centre line ``sigma`` (m) along from ``s`` in the
    frame of its tangent at ``s``, and its tangent's direction there; arrays of any shape (a
    batch's ``table`` pairing car ``i`` with ``s[i]``). Compiled code has a scalar twin,
    `centre_line_of`."""
    s, sigma = np.asarray(s, dtype=np.float64), np.asarray(sigma, dtype=np.float64)
    cuts = _breakpoints_within(grid, s, sigma)  # (..., k): t in (0, 1), sorted; 1 pads
    ends = np.concatenate([cuts, np.ones((*cuts.shape[:-1], 1))], axis=-1)
    starts = np.concatenate([np.zeros((*cuts.shape[:-1], 1)), cuts], axis=-1)
    x, y = np.zeros(s.shape), np.zeros(s.shape)
    w_re, w_im = np.ones(s.shape), np.zeros(s.shape)
    for j in range(ends.shape[-1]):  # a padded piece has length 0 and changes nothing
        start, length = s + sigma * starts[..., j], sigma * (ends[..., j] - starts[..., j])
        k0, c = _piece_curvature(grid, table, start, length)
        x, y, w_re, w_im = _chained(x, y, w_re, w_im, *clothoid_piece(k0, c, length))
    return x, y, w_re, w_im


def centre_line_of(
    grid: np.ndarray, table: np.ndarray, s: float, sigma: float
) -> tuple[float, float, float, float]:
    """`centre_line` of one point of one road ``(4, n)``, piece by piece in the order of the
    way (the twin that compiled code runs)."""
    low, high = min(s, s + sigma), max(s, s + sigma)
    first = np.searchsorted(grid, low, side="right")
    count = np.searchsorted(grid, high, side="left") - first
    x, y, w_re, w_im, start = 0.0, 0.0, 1.0, 0.0, 0.0
    for j in range(count + 1):
        if j < count:
            k = first + j if sigma > 0 else first + count - 1 - j
            end = (grid[k] - s) / sigma
        else:
            end = 1.0
        at, length = s + sigma * start, sigma * (end - start)
        k0, c = _piece_curvature(grid, table, at, length)
        x, y, w_re, w_im = _chained(x, y, w_re, w_im, *clothoid_piece(k0, c, length))
        start = end
    return x, y, w_re, w_im


def _piece_curvature(grid: np.ndarray, table: np.ndarray, start: Any, length: Any) -> Any:
    """``(k0, c)`` of the piece from ``start`` for ``length`` m: its segment is the one that
    holds its middle (a piece lies within one)."""
    sigma, kappa, slope, _, _ = centerline.segment(grid, table, start + length / 2.0)
    return kappa + slope * (sigma - length / 2.0), slope


def _chained(
    x: Any, y: Any, w_re: Any, w_im: Any, e_re: Any, e_im: Any, f_re: Any, f_im: Any
) -> tuple[Any, Any, Any, Any]:
    """The point and tangent after a piece ``(E, F)`` that starts at ``(x, y)`` heading
    ``w``: ``(x, y) + w F`` and ``w E``."""
    return (
        x + (w_re * f_re - w_im * f_im),
        y + (w_re * f_im + w_im * f_re),
        w_re * e_re - w_im * e_im,
        w_re * e_im + w_im * e_re,
    )


def _breakpoints_within(grid: np.ndarray, s: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """The breakpoints strictly inside ``[s, s + sigma]`` (either order) as fractions ``t`` of
    the way, sorted; ``(..., k)`` with ``k`` the most any point has, padded with 1."""
    low, high = np.minimum(s, s + sigma), np.maximum(s, s + sigma)
    first = np.searchsorted(grid, low, side="right")
    count = np.searchsorted(grid, high, side="left") - first
    most = int(count.max(initial=0))
    if most == 0:
        return np.ones((*s.shape, 0))
    index = first[..., None] + np.arange(most)
    inside = np.arange(most) < count[..., None]
    at = grid[np.minimum(index, len(grid) - 1)]
    safe = np.where(sigma == 0.0, 1.0, sigma)[..., None]
    return np.sort(np.where(inside, (at - s[..., None]) / safe, 1.0), axis=-1)
