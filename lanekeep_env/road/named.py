"""The roads the env names, and random ones: built from [Road][lanekeep_env.road.centerline.Road].

`straight`, `curve`, `s-curve`, `spiral` and `curve-jump` are fixed roads with a straight
lead-in; [RandomRoads][lanekeep_env.road.named.RandomRoads] draws seeded roads of clothoids and
arcs. `road_spec` turns the env's `road=` into one of them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.road.centerline import KAPPA_MAX, MAX_BREAKPOINTS, Road

RADIUS_MAX = 1e9
"""The largest radius a named curve takes, m: straight for any car."""


def from_pieces(pieces: list[tuple[float, float]], name: str) -> Road:
    """A road from `(length, curvature at its end)` pieces, starting straight at `s = 0`."""
    s, kappa = [0.0], [0.0]
    for length, end in pieces:
        checks.in_range("road piece length", length, 0.0, 1e6, "m")
        s.append(s[-1] + length)
        kappa.append(end)
    return Road(np.array(s), np.array(kappa), name)


def straight() -> Road:
    return Road(np.zeros(1), np.zeros(1), "straight")


def curve(
    radius: float = 100.0,
    lead: float = 10.0,
    clothoid: float = 20.0,
    arc: float = 30.0,
    left: bool = True,
) -> Road:
    """Straight, clothoid, arc of `radius` (m), clothoid, straight.

    Args:
        radius: radius of the arc, m, in `[5, 1e9]`.
        lead: length of the straight lead-in, m.
        clothoid: length of each clothoid, into and out of the arc, m.
        arc: length of the arc, m.
        left: True for a left turn (positive curvature), False for a right one.

    Returns:
        The road, named `"curve"`, straight again after `lead + 2 clothoid + arc` m.
    Raises:
        ValueError: a radius below 5 m (`1/KAPPA_MAX`) or above 1e9 m, a length not in
            `(0, 1e6]` m, or a road whose curvature changes faster than 10 1/m^2.
        TypeError: a value that is not a real number, or `left` that is not a bool.
    """
    kappa = _signed_curvature(radius, left)
    return from_pieces([(lead, 0.0), (clothoid, kappa), (arc, kappa), (clothoid, 0.0)], "curve")


def s_curve(
    radius: float = 100.0, lead: float = 10.0, clothoid: float = 15.0, arc: float = 15.0
) -> Road:
    """Straight, a left arc of `radius`, a right one, straight: clothoids in between.

    Args:
        radius: radius of both arcs, m, in `[5, 1e9]`.
        lead: length of the straight lead-in, m.
        clothoid: length of the clothoids into the first arc and out of the second, m; the
            one from left to right is twice as long.
        arc: length of each arc, m.

    Returns:
        The road, named `"s-curve"`.
    Raises:
        ValueError: a radius below 5 m (`1/KAPPA_MAX`) or above 1e9 m, a length not in
            `(0, 1e6]` m, or a road whose curvature changes faster than 10 1/m^2.
        TypeError: a value that is not a real number.
    """
    k = _signed_curvature(radius, True)
    pieces = [(lead, 0.0), (clothoid, k), (arc, k), (2 * clothoid, -k), (arc, -k), (clothoid, 0.0)]
    return from_pieces(pieces, "s-curve")


def spiral(radius: float = 50.0, lead: float = 10.0, length: float = 90.0) -> Road:
    """Straight, then a clothoid whose radius decreases to `radius` (m) over `length`.

    Args:
        radius: the radius at the end of the clothoid, m, in `[5, 1e9]`; an arc of it beyond.
        lead: length of the straight lead-in, m.
        length: length of the clothoid, m.

    Returns:
        The road, named `"spiral"`.
    Raises:
        ValueError: a radius below 5 m (`1/KAPPA_MAX`) or above 1e9 m, a length not in
            `(0, 1e6]` m, or a road whose curvature changes faster than 10 1/m^2.
        TypeError: a value that is not a real number.
    """
    return from_pieces([(lead, 0.0), (length, _signed_curvature(radius, True))], "spiral")


def curve_jump(radius: float = 100.0, lead: float = 10.0, arc: float = 60.0) -> Road:
    """Straight, then at once an arc of `radius`: a curvature step (over 0.1 m), which a
    lagged actuator cannot follow; the filters need a preview of the lag to meet it.

    Args:
        radius: radius of the arc, m, in `[5, 1e9]`.
        lead: length of the straight lead-in, m.
        arc: length of the arc, m; the road then steps back to straight (over 0.1 m).

    Returns:
        The road, named `"curve-jump"`.
    Raises:
        ValueError: a radius below 5 m (`1/KAPPA_MAX`) or above 1e9 m, a length not in
            `(0, 1e6]` m, or a road whose curvature changes faster than 10 1/m^2.
        TypeError: a value that is not a real number.
    """
    kappa = _signed_curvature(radius, True)
    return from_pieces([(lead, 0.0), (0.1, kappa), (arc, kappa), (0.1, 0.0)], "curve-jump")


def _signed_curvature(radius: float, left: bool) -> float:
    radius = checks.in_range("radius", radius, 1.0 / KAPPA_MAX, RADIUS_MAX, "m", low_open=False)
    return (1.0 if checks.flag("left", left) else -1.0) / radius


@dataclass(frozen=True)
class RandomRoads:
    """Seeded random roads of clothoids and arcs on a grid of `cell` m.

    Each cell after a straight first one is, with probability `arc`, an arc (the curvature
    held), else a clothoid to a curvature drawn uniformly within `+-kappa_rate_max * cell` of
    the last, cut to `|kappa| <= kappa_max`. Curvature is continuous along every road.
    `road="random"` is `RandomRoads()`.

    Attributes:
        kappa_max: the sharpest curvature, 1/m, in `(0, 0.2]` (default 0.01: a radius of at
            least 100 m).
        kappa_rate_max: the fastest change of curvature, 1/m^2, in `(0, 1]` (default 5e-4).
        cell: the length of each piece, m, in `[0.1, 1e4]` (default 10).
        arc: the probability that a piece is an arc, in `[0, 1]` (default 0.3).

    Raises:
        ValueError: a value out of its range.
        TypeError: a value that is not a real number.
    """

    kappa_max: float = 0.01  # 1/m: a radius of at least 100 m
    kappa_rate_max: float = 5e-4  # 1/m^2
    cell: float = 10.0  # m
    arc: float = 0.3

    def __post_init__(self) -> None:
        bounds = {
            "kappa_max": (0.0, KAPPA_MAX, "1/m", True),
            "kappa_rate_max": (0.0, 1.0, "1/m^2", True),
            "cell": (0.1, 1e4, "m", False),
            "arc": (0.0, 1.0, "", False),
        }
        for name, (low, high, unit, low_open) in bounds.items():  # kept as floats: JSON's own
            value = checks.in_range(name, getattr(self, name), low, high, unit, low_open)
            object.__setattr__(self, name, float(value))

    def _walk(self, kappa: float, change: float) -> float:
        """One step of the walk cut at the bound, on floats: sequential by nature, and a
        float's min and max are exactly numpy's clip (a long road draws in milliseconds)."""
        return min(max(kappa + change, -self.kappa_max), self.kappa_max)

    def draw(self, rng: np.random.Generator, length: float, n: int | None = None) -> Road:
        """One road (`n=None`) or `n` roads `(n, cells)` covering `length` m.

        One number of `rng` per call, whatever the length, and a longer road drawn from the
        same generator state extends a shorter one.

        Args:
            rng: the generator to draw with (the env's `np_random`).
            length: the arc length the road must cover, m.
            n: the number of roads, for a batch; None for one.

        Returns:
            A road named `"random"` with breakpoints every `cell` m: `kappa` of shape
                `(cells,)`, or `(n, cells)` for a batch.

        Raises:
            ValueError: the road would need more than 100,000 cells.
        """
        s, kappa = self.curvatures(rng, length, n)
        return Road(s, kappa, "random")

    def curvatures(
        self, rng: np.random.Generator, length: float, n: int | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """`draw`'s breakpoints and curvatures, without the `Road` around them: for many
        roads drawn with a generator each, stacked into one batch road and checked once."""
        cells = math.ceil(length / self.cell) + 2
        if cells > MAX_BREAKPOINTS:
            raise ValueError(
                f"a random road of {length:g} m needs {cells:,} cells of "
                f"{self.cell} m (at most {MAX_BREAKPOINTS:,}): use larger cells or "
                "shorter episodes"
            )
        # Each cell's two numbers drawn together, so that a longer road extends a shorter one
        # drawn with the same generator (an env with a curvature preview drives the same road).
        # One number of rng per road, whatever its length: the next reset's road is the same.
        child = np.random.default_rng(int(rng.integers(2**63)))
        draws = child.uniform(0.0, 1.0, (1 if n is None else n, cells - 2, 2))
        change = (2.0 * draws[..., 0] - 1.0) * self.kappa_rate_max * self.cell
        change *= draws[..., 1] >= self.arc
        kappa = np.zeros((len(change), cells))
        for row, steps in zip(kappa, change.tolist(), strict=True):
            row[2:] = list(itertools.accumulate(steps, self._walk, initial=0.0))[1:]
        s = np.arange(cells, dtype=np.float64) * self.cell
        return s, kappa if n is not None else kappa[0]


NAMED_ROADS = {
    "straight": straight,
    "curve": curve,
    "s-curve": s_curve,
    "spiral": spiral,
    "curve-jump": curve_jump,
}
ROAD_NAMES = (*NAMED_ROADS, "random")


def road_spec(road: object) -> Road | RandomRoads:
    """What the env's `road=` takes: a name of `ROAD_NAMES`, a `Road`, a `RandomRoads`
    (`"random"` is `RandomRoads()`) or the JSON form of either (`to_json`)."""
    if isinstance(road, Mapping):
        road = from_json(road)
    if isinstance(road, (Road, RandomRoads)):
        if isinstance(road, Road) and road.kappa.ndim != 1:
            raise ValueError("road: give one road (kappa of shape (n,)), not a batch")
        return road
    name = checks.choice("road", road, ROAD_NAMES)
    return RandomRoads() if name == "random" else NAMED_ROADS[name]()


def to_json(spec: Road | RandomRoads) -> dict[str, Any]:
    """The JSON form of a road (what `run.json` and `env.spec.to_json()` record):
    `{"type": "Road", "s": [...], "kappa": [...], "name": ...}` or
    `{"type": "RandomRoads", "kappa_max": ..., ...}`; `from_json` inverts it exactly
    (floats go through JSON's shortest round-trip repr)."""
    if isinstance(spec, Road):
        if spec.kappa.ndim != 1:
            raise ValueError("to_json: give one road (kappa of shape (n,)), not a batch")
        return {
            "type": "Road",
            "s": spec.s.tolist(),
            "kappa": spec.kappa.tolist(),
            "name": spec.name,
        }
    if isinstance(spec, RandomRoads):
        return {"type": "RandomRoads", **dataclasses.asdict(spec)}
    raise TypeError(f"road={spec!r}: to_json takes a Road or a RandomRoads")


def from_json(form: Mapping[str, Any]) -> Road | RandomRoads:
    """The road of a JSON form of `to_json`; an error naming any key it does not take."""
    if any(not isinstance(key, str) for key in form):
        raise TypeError(f"road={dict(form)!r}: its keys must be strings"[:300])
    kind = checks.choice("road type", form.get("type"), tuple(JSON_FIELDS))
    fields = JSON_FIELDS[kind]
    unknown = sorted(set(form) - {"type", *fields})
    if unknown:
        raise TypeError(f"road {kind} got unknown keys {unknown}; it takes {list(fields)}")
    values = {key: value for key, value in form.items() if key != "type"}
    if kind == "Road":
        missing = sorted({"s", "kappa"} - set(values))
        if missing:
            raise TypeError(f"road Road needs the keys {missing}")
        return Road(
            np.asarray(values["s"]), np.asarray(values["kappa"]), values.get("name", "custom")
        )
    return RandomRoads(**values)


JSON_FIELDS = {
    "Road": ("s", "kappa", "name"),
    "RandomRoads": tuple(f.name for f in dataclasses.fields(RandomRoads)),
}


def spec_max_curvature(spec: Road | RandomRoads) -> float:
    return spec.kappa_max if isinstance(spec, RandomRoads) else spec.max_curvature


def spec_max_slope(spec: Road | RandomRoads) -> float:
    return spec.kappa_rate_max if isinstance(spec, RandomRoads) else spec.max_curvature_slope
