"""Road geometry: a centre line of piecewise-linear curvature, as pure functions of arc length.

A [Road][lanekeep_env.road.centerline.Road] is given by breakpoints `s_0 = 0 < s_1 < ... < s_n`
(m) and the curvature `kappa_i` (1/m, positive turning left) at each. Between breakpoints the
curvature is linear in `s` (a clothoid; an arc where both ends agree), and beyond the last one it
stays constant, so a road goes on for ever. Before `s = 0` it is an arc of the first curvature.

With `K1(s) = int_0^s kappa` (the tangent's angle) and `K2(s) = int_0^s K1`, both closed form
on each segment, the road's effect on the small-angle model over a hold is exact (see
`hold_offset`). Every function takes one `s` as a float or many as an array; a road's
`kappa` may also be `(N, n)`, one row per car of a batch sharing the breakpoints (the random
roads of `lanekeep_env.road.named` do). The roads the env names are built in that module.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core import checks, ops
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import Params

Array = NDArray[np.float64]
KAPPA_MAX = 0.2
"""The sharpest curvature a road may have, 1/m: a radius of 5 m, a hairpin."""
SLOPE_MAX = 10.0
"""The fastest change of curvature, 1/m^2: from straight to the sharpest curve in 2 cm."""
MAX_BREAKPOINTS = 100_000


@dataclass(frozen=True, eq=False)
class Road:
    """A centre line: curvature `kappa` (1/m) at breakpoints `s` (m), linear in between.

    A clothoid between breakpoints (an arc where both ends agree), constant beyond the last
    one, and an arc of the first curvature before `s = 0`. The arrays are checked once and
    made read-only.

    Attributes:
        s: the breakpoints, m: `s[0] = 0`, increasing, 1 to 100,000 of them.
        kappa: the curvature at each breakpoint, 1/m, positive turning left, `|kappa| <= 0.2`
            (`KAPPA_MAX`); shape `(n,)`, or `(N, n)` for a batch of N cars' roads.
        name: a name for the road, shown in records (default `"custom"`).
        table: computed, not an argument: `(4, n)` or `(N, 4, n)`, kappa (1/m), dkappa/ds
            (1/m^2), K1 (rad) and K2 (m) at the breakpoints.

    Raises:
        ValueError: the arrays are not finite or of those shapes, `s` does not start at 0 or
            does not increase, `|kappa|` exceeds `KAPPA_MAX`, the curvature changes faster
            than `SLOPE_MAX` (10 1/m^2), or the road is so long that K1 and K2 overflow.
        TypeError: the arrays hold no real numbers, or `name` is not a string.
    """

    s: Array
    kappa: Array
    name: str = "custom"
    table: Array = field(init=False, repr=False)
    """`(4, n)`, or `(N, 4, n)` for a batch: kappa, dkappa/ds, K1 and K2 at the breakpoints."""

    def __post_init__(self) -> None:
        s = _finite_array("s", self.s)
        kappa = _finite_array("kappa", self.kappa)
        if not isinstance(self.name, str):
            raise TypeError(f"road name={self.name!r}: must be a string")
        if s.ndim != 1 or not 1 <= len(s) <= MAX_BREAKPOINTS:
            raise ValueError(f"road s must be 1 to {MAX_BREAKPOINTS:,} breakpoints, got {s.shape}")
        if kappa.shape[-1:] != s.shape or kappa.ndim > 2:
            raise ValueError(
                f"road kappa must have shape {s.shape} (or (N, {len(s)})), got {kappa.shape}"
            )
        if s[0] != 0.0:
            raise ValueError(f"road s[0]={float(s[0])}: a road starts at s = 0")
        steps = np.diff(s)
        if np.any(steps <= 0):
            i = int(np.flatnonzero(steps <= 0)[0])
            raise ValueError(
                f"road s must increase: s[{i}]={float(s[i])} then s[{i + 1}]={float(s[i + 1])}"
            )
        if np.any(np.abs(kappa) > KAPPA_MAX):
            raise ValueError(
                f"road kappa={float(np.abs(kappa).max())} 1/m: must satisfy |kappa| "
                f"<= {KAPPA_MAX} (a radius of at least {1 / KAPPA_MAX:g} m)"
            )
        with np.errstate(over="ignore", invalid="ignore"):  # refused just below, by name
            table = _table(s, kappa)
        if not np.all(np.isfinite(table)):  # the integrals K1, K2 overflow on absurd lengths
            raise ValueError(
                f"road s up to {float(s[-1]):g} m: the curvature's integrals "
                "K1 and K2 overflow float64 on a road so long; give breakpoints "
                "of a road that a car can drive"
            )
        for name, value in (("s", s), ("kappa", kappa), ("table", table)):
            value.flags.writeable = False  # checked once: no changing it behind the tables' back
            object.__setattr__(self, name, value)

    def with_rows(self, rows: NDArray[np.intp], kappa: Array) -> Road:
        """A batch with the curvature of cars `rows` replaced by `kappa` `(len(rows), n)`:
        only their tables are computed anew (a vector env's autoreset).

        Args:
            rows: the indices of the cars whose roads are replaced.
            kappa: their new curvatures at the same breakpoints, 1/m, `(len(rows), n)`.

        Returns:
            A new batch road; this one is unchanged.

        Raises:
            ValueError: this road is not a batch, `kappa` is not of that shape, or its
                curvatures are refused as any road's.
        """
        rows = np.asarray(rows)
        if self.kappa.ndim != 2:
            raise ValueError("with_rows replaces rows of a batch road (kappa of shape (N, n))")
        fresh = Road(self.s, kappa, self.name)  # checks the new curvatures as any road's
        if fresh.kappa.shape != (len(rows), len(self.s)):
            raise ValueError(
                f"with_rows: kappa must have shape ({len(rows)}, {len(self.s)}), "
                f"one row per car replaced, got {fresh.kappa.shape}"
            )
        table, curvature = self.table.copy(), self.kappa.copy()
        table[rows], curvature[rows] = fresh.table, fresh.kappa
        road = object.__new__(Road)
        for name, value in (("s", self.s), ("kappa", curvature), ("table", table)):
            value.flags.writeable = False
            object.__setattr__(road, name, value)
        object.__setattr__(road, "name", self.name)
        return road

    @property
    def max_curvature(self) -> float:
        """The largest `|kappa|` anywhere on the road, 1/m."""
        return float(np.abs(self.kappa).max())

    @property
    def max_curvature_slope(self) -> float:
        """The largest `|dkappa/ds|`, 1/m^2."""
        return float(np.abs(self.table[..., 1, :]).max())

    @property
    def is_straight(self) -> bool:
        """Whether the curvature is 0 everywhere."""
        return not np.any(self.kappa)

    def row(self, i: int) -> Road:
        """Car `i`'s road of a batch `(N, n)`; a single road is its own row."""
        return Road(self.s, self.kappa[i], self.name) if self.kappa.ndim == 2 else self

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Road)
            and self.s.shape == other.s.shape
            and self.kappa.shape == other.kappa.shape
            and bool(np.all(self.s == other.s))
            and bool(np.all(self.kappa == other.kappa))
        )

    def __hash__(self) -> int:
        return hash((self.s.tobytes(), self.kappa.tobytes()))

    def __reduce__(self) -> Any:
        return Road, (self.s, self.kappa, self.name)


def _finite_array(name: str, value: ArrayLike) -> Array:
    arr = checks.numeric_array(f"road {name}", value)  # numbers: no strings, no bools
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"road {name} must be finite, got {arr.tolist()!r}"[:300])
    return arr


def _table(s: Array, kappa: Array) -> Array:
    """`Road.table` of breakpoints `s` and curvatures `kappa` `(n,)` or `(N, n)`;
    a ValueError if the curvature changes faster than `SLOPE_MAX`."""
    steps = np.diff(s)
    first = np.zeros((*kappa.shape[:-1], 1))  # slope 0 after the last breakpoint, K = 0 at 0
    slope = np.concatenate([np.diff(kappa, axis=-1) / steps, first], axis=-1)
    if np.any(np.abs(slope) > SLOPE_MAX * (1.0 + 1e-9)):  # a step of exactly the bound passes
        raise ValueError(
            f"road kappa changes by up to {float(np.abs(slope).max()):.3g} 1/m per "
            f"m: |dkappa/ds| must be <= {SLOPE_MAX:g} 1/m^2 (spread a curvature "
            "step over a short clothoid)"
        )
    k1_steps = (kappa[..., :-1] + kappa[..., 1:]) / 2.0 * steps
    k1 = np.cumsum(np.concatenate([first, k1_steps], axis=-1), axis=-1)
    start, rise = kappa[..., :-1], slope[..., :-1]
    k2_steps = k1[..., :-1] * steps + start * steps**2 / 2.0 + rise * steps**3 / 6.0
    k2 = np.cumsum(np.concatenate([first, k2_steps], axis=-1), axis=-1)
    return np.stack([kappa, slope, k1, k2], axis=-2)


Segment = tuple[Scalar, Scalar, Scalar, Scalar, Scalar]


def segment(grid: Array, table: Array, s: Scalar) -> Segment:
    """`(sigma, kappa_i, slope_i, K1_i, K2_i)` of the segment of breakpoints `grid` holding
    `s`, with `sigma` the distance from its start; `table` is a road's `Road.table`
    (a batch's pairs car `i` with `s[i]`). Before `s = 0` the road is an arc: slope 0.
    Compiled code has its own twin of this lookup (`lanekeep_env.compiled`); the math on
    top of it is shared."""
    if not isinstance(s, np.ndarray):  # the method: np.searchsorted's wrapper costs 0.7 us
        i = int(grid.searchsorted(s, side="right")) - 1
        if i < 0:
            return s, float(table[0, 0]), 0.0, 0.0, 0.0
        kappa, slope, k1, k2 = table[:, i].tolist()
        return s - float(grid[i]), kappa, slope, k1, k2
    index = np.searchsorted(grid, s, side="right") - 1
    before = index < 0
    index = np.maximum(index, 0)
    if table.ndim == 2:
        columns = table[:, index]
    else:  # car i (the leading axis of s) reads its own row
        rows = np.arange(len(table)).reshape((-1,) + (1,) * (index.ndim - 1))
        columns = np.moveaxis(table[rows, :, index], -1, 0)
    kappa, slope, k1, k2 = columns
    return s - grid[index], kappa, np.where(before, 0.0, slope), k1, k2


def constant_stretch(grid: Array, table: Array, s: Any) -> tuple[Any, Any, Any]:
    """`(kappa, low, high)`: the curvature at `s` and the stretch `[low, high]` of road around
    `s` over which it stays that, where the segment holding `s` is an arc or a straight (slope
    0; the first one joined to the arc before `s = 0`, the last one going on for ever). Where a
    clothoid holds `s`, the stretch is empty (`low = inf`, `high = -inf`) and `kappa` the
    curvature at the clothoid's start. `s` an array (of
    any shape, a batch's `table` pairing car `i` with `s[i]`); compiled code has a twin for one
    `s` (`lanekeep_env.compiled`)."""
    s = np.asarray(s, dtype=np.float64)
    index = np.searchsorted(grid, s, side="right") - 1
    j = np.maximum(index, 0)
    if table.ndim == 2:
        kappa, slope = table[0, j], table[1, j]
    else:
        rows = np.arange(len(table)).reshape((-1,) + (1,) * (j.ndim - 1))
        kappa, slope = table[rows, 0, j], table[rows, 1, j]
    ends = np.append(grid[1:], math.inf)
    arc, before = slope == 0.0, index < 0
    low = np.where(arc, np.where(j == 0, -math.inf, grid[j]), math.inf)
    high = np.where(arc, ends[j], -math.inf)
    low, high = np.where(before, -math.inf, low), np.where(before & ~arc, 0.0, high)
    return kappa, low, high


def curvature_of(grid: Array, table: Array, s: Scalar) -> Scalar:
    """`kappa(s)`, 1/m."""
    sigma, kappa, slope, _, _ = segment(grid, table, s)
    return kappa + slope * sigma


def slope_within(grid: Array, table: Array, low: float, high: float) -> float:
    """The largest `|dkappa/ds|` (1/m^2) of the segments that `[low, high]` meets (the
    first segment's where it reaches before `s = 0`: a bound, not less), for one road
    `(4, n)`; compiled code runs it too."""
    first = max(int(np.searchsorted(grid, low, side="right")) - 1, 0)
    last = max(int(np.searchsorted(grid, high, side="right")) - 1, 0)
    steepest = 0.0
    for i in range(first, last + 1):
        steepest = max(steepest, abs(float(table[1, i])))
    return steepest


def curvature_slope_of(grid: Array, table: Array, s: Scalar) -> Scalar:
    """`dkappa/ds` at `s` (the segment ahead at a breakpoint), 1/m^2."""
    return segment(grid, table, s)[2]


def heading_of(grid: Array, table: Array, s: Scalar) -> Scalar:
    """`K1(s) = int_0^s kappa`: the tangent's angle at `s` from the one at 0, rad."""
    return heading_on(segment(grid, table, s))


def heading_integral_of(grid: Array, table: Array, s: Scalar) -> Scalar:
    """`K2(s) = int_0^s K1`, m."""
    return heading_integral_on(segment(grid, table, s))


def heading_on(at: Segment) -> Scalar:
    """`K1` at a point given by its `segment` lookup."""
    sigma, kappa, slope, k1, _ = at
    return k1 + sigma * (kappa + sigma * slope / 2.0)


def heading_integral_on(at: Segment) -> Scalar:
    """`K2` at a point given by its `segment` lookup."""
    sigma, kappa, slope, k1, k2 = at
    return k2 + sigma * (k1 + sigma * (kappa / 2.0 + sigma * slope / 6.0))


def hold_offset_of(grid: Array, table: Array, s: Scalar, ds: float) -> tuple[Scalar, Scalar]:
    """What the road adds to `(y_R, psi)` of the small-angle model while the car drives from
    `s` to `s + ds` at constant speed: `dpsi/dt = ... - V kappa` integrates to
    `-(K1(s + ds) - K1(s))`, and `dy/dt = V psi` to `-(K2(s + ds) - K2(s) - ds K1(s))`.
    Exact for any number of breakpoints crossed. Within one segment (the common case: a hold
    is shorter than a segment) the differences are taken in closed form from the segment's own
    curvature, `ds kappa(s) + ds^2 slope/2` and `ds^2 kappa(s)/2 + ds^3 slope/6`, since
    `K1` and `K2` grow with `s` and their differences would lose digits far along a road
    (a relative 3e-2 at 3e6 m)."""
    end = s + ds
    here_at, end_at = segment(grid, table, s), segment(grid, table, end)
    heading, heading_end = heading_on(here_at), heading_on(end_at)
    integral, integral_end = heading_integral_on(here_at), heading_integral_on(end_at)
    sigma, kappa, slope = here_at[0], here_at[1], here_at[2]
    far_dy, far_dpsi = -(integral_end - integral - ds * heading), -(heading_end - heading)
    here = kappa + slope * sigma  # kappa(s)
    near_dy = -(ds * ds * (here / 2.0 + ds * slope / 6.0))
    near_dpsi = -(ds * (here + ds * slope / 2.0))
    # One segment: the same start (a segment's start is s - sigma), on the same side of s = 0.
    same = (s - sigma == end - end_at[0]) & ((s < 0.0) == (end < 0.0))
    return ops.select(same, near_dy, far_dy), ops.select(same, near_dpsi, far_dpsi)


def curvature(rd: Road, s: Scalar) -> Scalar:
    return curvature_of(rd.s, rd.table, s)


def curvature_slope(rd: Road, s: Scalar) -> Scalar:
    return curvature_slope_of(rd.s, rd.table, s)


def heading(rd: Road, s: Scalar) -> Scalar:
    return heading_of(rd.s, rd.table, s)


def heading_integral(rd: Road, s: Scalar) -> Scalar:
    return heading_integral_of(rd.s, rd.table, s)


def hold_offset(rd: Road, s: Scalar, ds: float) -> tuple[Scalar, Scalar]:
    """`hold_offset_of` on road `rd`."""
    return hold_offset_of(rd.s, rd.table, s, ds)


def lane_narrowing(p: Params, kappa_max: float) -> float:
    """How far (m) a box corner can sit inside the straight-lane boundary yet outside the curved
    one, on roads with `|kappa| <= kappa_max`.

    In the frame of the road's tangent at the rear axle, a corner lies within `d =
    hypot(l + l_f, w/2)` of the axle, and a lane boundary is a curve through `(0, +-y_max)`
    tangent to the axis with curvature at most `1/rho`, `rho = 1/kappa_max - y_max`. Such a
    curve stays within the sagitta `rho - sqrt(rho^2 - x^2)` of its tangent at abscissa `x`,
    so a corner with `|y| <= y_max - delta`, `delta = rho - sqrt(rho^2 - d^2)`, is in the lane.

    Args:
        p: the car and lane; reads `l`, `l_f`, `w` and `y_max` (m).
        kappa_max: the sharpest curvature of the roads, 1/m (0 or less: a straight road).

    Returns:
        The narrowing `delta`, m, by which the filters' lane is narrower on each side (0 on a
            straight road).

    Raises:
        ValueError: the curvature is too sharp for this car and lane: `1/kappa_max - y_max`
            does not exceed the car's reach `hypot(l + l_f, w/2)`.
    """
    if kappa_max <= 0.0:
        return 0.0
    reach = math.hypot(p.l + p.l_f, p.w / 2.0)
    rho = 1.0 / kappa_max - p.y_max
    if rho <= reach:
        raise ValueError(
            f"road curvature {kappa_max:g} 1/m: too sharp for this car and lane "
            f"(radius {1 / kappa_max:g} m <= y_max + the car's reach)"
        )
    return rho - math.sqrt(rho * rho - reach * reach)


def lane_within(p: Params, kappa_max: float, margin: float = 0.0) -> Params:
    """`p` with its lane narrowed for roads of curvature up to `kappa_max`
    (`lane_narrowing`) and by `margin` (m) more on each side; `p` itself where nothing
    narrows it. The env's course and the filters' design both narrow the lane here."""
    narrowing = lane_narrowing(p, kappa_max)
    if not narrowing + margin:
        return p
    return dataclasses.replace(p, y_max=p.y_max - narrowing - margin)


def check_road(kappa_max: float, p: Params, u_max: float, slope_max: float = 0.0) -> None:
    """A ValueError unless the lag-compensating feedforward `l kappa + xi l V dkappa/ds` stays
    inside the steering limit for curvatures up to `kappa_max` changing at up to
    `slope_max` (1/m^2), and the lane narrowed by `lane_narrowing` still holds the car."""
    ahead = p.l * kappa_max + p.xi * p.l * p.V * slope_max
    if ahead >= u_max:
        raise ValueError(
            f"road curvature {kappa_max:g} 1/m (changing at {slope_max:g} 1/m^2) "
            f"needs steering l kappa + xi l V dkappa/ds = {ahead:.3g} to follow, "
            f"beyond the steering limit u_max = {u_max:.3g}: use a larger radius, "
            "longer clothoids or a larger delta_max"
        )
    narrowed = p.y_max - lane_narrowing(p, kappa_max)
    if narrowed <= p.w / 2.0:
        raise ValueError(
            f"road curvature {kappa_max:g} 1/m: the lane narrowed for the curve "
            f"({narrowed:.3g} m half-width) no longer holds the car (w/2 = {p.w / 2})"
        )
