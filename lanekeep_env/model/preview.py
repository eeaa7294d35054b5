"""The road ahead, for the every-instant filter on a curved road: a preview of the curvature.

On a curved road the filters work in `(y_R, psi, e - l kappa)`: the steering beyond what the
curve needs. Where the curvature changes faster than the lag can follow (the 0.1 m clothoid of
`curve-jump`, at 0.1 1/m^2), `e - l kappa` falls as fast as `kappa` rises, and so does the
filter's own barrier, within a fraction of a period: no command of one hold can make up for
it. A filter given the road `preview` seconds ahead instead reads the steering beyond the
*mean* curvature of the next `P = V preview` metres,

    kappa_P(s) = (1/P) int_s^{s+P} kappa = (K1(s + P) - K1(s)) / P,

which starts to turn `P` metres before the road does and, with it, the filter's command:
`kappa_P' = (kappa(s + P) - kappa(s)) / P` is at most `2 kappa_max / P` however steep the road.
The lane barrier `h` is the road's own (the prediction of `(y_R, psi)` over the hold is exact,
`lanekeep_env.road.hold_offset_of`); only the filter's own barrier reads `kappa_P`.

Because the road's curvature is continuous (`lanekeep_env.road.Road` is piecewise linear),
`kappa_P` is continuously differentiable and piecewise twice so, its second derivative
`(kappa'(s + P) - kappa'(s)) / P` bounded on each piece: the own barrier's rate along a hold is
Lipschitz, which is what the every-instant filter's chord margin needs
(`lanekeep_env.model.hold_bounds`). With `kappa` itself the rate would jump at every
breakpoint, and the proof of the margin would not hold: so on a curved road the every-instant
filter takes a preview (the lag-free CBF, whose barrier does not read the steering, takes one
too; it changes nothing there).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road
from lanekeep_env.core import checks
from lanekeep_env.core.ops import Scalar
from lanekeep_env.road.centerline import Road

Array = NDArray[np.float64]
PREVIEW_MAX = 10.0
"""The longest preview, s."""


class RoadAhead(NamedTuple):
    """What the every-instant filter knows of the road: each car's arc length `s` (m), the
    road's breakpoints `grid` and `table` (`lanekeep_env.road.Road`), and how far it looks
    ahead, `distance = V preview` (m)."""

    s: Any
    grid: Array
    table: Array
    distance: float


class RoadBounds(NamedTuple):
    """What bounds the barriers' second derivatives on a road: its sharpest curvature
    (1/m), its fastest change of curvature (1/m^2) and the preview's distance (m); the first
    two floats, or `(N,)` arrays for a batch of roads (a row per car: `road_extremes`)."""

    kappa_max: Any
    slope_max: Any
    distance: float


def ahead_on(rd: Road, s: Any, preview: float, V: float, cars: int | None) -> RoadAhead:
    """The `RoadAhead` of cars at `s` on `rd`, looking `preview` s ahead at speed `V`: one car
    (`cars=None`; `s` a number or of one entry) or a batch of `cars` (`s` of one entry each,
    and `rd` one road or a batch of as many rows). A ValueError names a shape or value that
    does not fit."""
    try:
        at = np.asarray(s, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"s={s!r}: the arc length must be a number or an array of them") from None
    if not np.all(np.isfinite(at)):
        raise ValueError(f"s={s!r}: the arc length must be finite")
    rows = rd.table.shape[0] if rd.table.ndim == 3 else None
    road_is = "one road" if rows is None else f"a batch road of {rows} row(s)"
    if cars is None:
        if at.size != 1 or rows is not None:
            raise ValueError(
                f"one state takes one arc length and one road, not s of shape {at.shape} "
                f"and {road_is}"
            )
        return RoadAhead(float(at.reshape(())), rd.s, rd.table, preview * V)
    if at.size == 1:  # one arc length for every car, as the one-step filter takes it
        at = np.full(cars, float(at.reshape(())))
    if at.shape != (cars,) or rows not in (None, cars):
        raise ValueError(
            f"a batch of {cars} states takes one arc length or one each (s of shape "
            f"{at.shape}) and one road or a batch road of a row each, not {road_is}"
        )
    return RoadAhead(at, rd.s, rd.table, preview * V)


def road_extremes(table: Array) -> tuple[Any, Any]:
    """The sharpest curvature (1/m) and the fastest change of it (1/m^2) of a road's `table`:
    floats, or for a batch's `(N, 4, n)` table `(N,)` arrays, each car's own road's."""
    kappa, slope = np.abs(table[..., 0, :]).max(axis=-1), np.abs(table[..., 1, :]).max(axis=-1)
    return (float(kappa), float(slope)) if table.ndim == 2 else (kappa, slope)


def previewed_curvature(grid: Array, table: Array, s: Scalar, distance: float) -> Scalar:
    """`kappa_P(s)`: the mean curvature over `[s, s + distance]`, 1/m; from the road's offset
    over that stretch (`road.hold_offset_of`: `-(K1(s + P) - K1(s))`), which keeps its digits
    far along a road."""
    return -road.hold_offset_of(grid, table, s, distance)[1] / distance


def reference_rates(b: RoadBounds) -> tuple[Any, Any]:
    """Bounds on `|kappa_P'|` (1/m^2) and `|kappa_P''|` (1/m^3, almost everywhere): the
    mean-value theorem gives `|kappa_P'| <= min(slope_max, 2 kappa_max / P)`, and
    `kappa_P'' = (kappa'(s + P) - kappa'(s)) / P`. Floats, or arrays of a row per car."""
    return np.minimum(b.slope_max, 2.0 * b.kappa_max / b.distance), 2.0 * b.slope_max / b.distance


def check_preview(
    who: str, preview: object, count: object, curved: bool, feedforward: str = "full"
) -> float | None:
    """The preview (s, in `(0, PREVIEW_MAX]`) or None; a ValueError where it is given without
    `instants` or on a straight road, where `instants` on a curved road have none, or beside a
    `feedforward` other than `"full"` (the every-instant filter predicts with the whole road)."""
    if count is not None and feedforward != "full":
        raise ValueError(
            f"{who}: instants={count} predict the hold with the whole road; "
            f"feedforward={feedforward!r} is the one-step filter's"
        )
    if preview is None:
        if count is not None and curved:
            raise ValueError(
                f"{who}: instants={count} on a curved road needs preview= (s, e.g. 0.3): a "
                "barrier that reads the steering reads e - l kappa there, whose rate jumps at "
                "each breakpoint of the road, and the preview's mean curvature is smooth "
                "(docs/guarantees.md)"
            )
        return None
    try:
        preview = checks.in_range("preview", preview, 0.0, PREVIEW_MAX, "s")
    except (TypeError, ValueError) as error:
        raise type(error)(f"{who}: {error}") from None
    if count is None:
        raise ValueError(f"{who}: preview={preview} needs instants= (e.g. 16)")
    if not curved:
        raise ValueError(
            f"{who}: preview={preview} on a straight road, which has no curvature to preview "
            "(it only takes effect with road_curvature > 0)"
        )
    return preview


def check_preview_road(who: str, preview: float | None, V: float, travel: float) -> None:
    """A ValueError where the preview looks farther ahead than the road an episode drives,
    `travel` (m; `lanekeep_env.envs.course.Course.travel`). Beyond its last breakpoint a
    road keeps its curvature, so reading there is exact; a preview that long previews more than
    the episode will drive."""
    if preview is not None and preview * V > travel:
        raise ValueError(
            f"{who}: preview={preview} s looks {preview * V:.4g} m ahead at V={V} m/s, "
            f"longer than the road an episode drives ({travel:.4g} m)"
        )
