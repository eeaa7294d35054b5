"""The paper's symbols as one frozen, validated dataclass (Table I defaults).

Every pure function of the package takes a [Params][lanekeep_env.core.params.Params]; the env
builds one from its keyword arguments, and a filter derives its own with `dataclasses.replace`.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Callable, Hashable
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any, TypeVar

from lanekeep_env.core.checks import real_number

T = TypeVar("T")

MODEL_FIELDS = ("l", "l_f", "l_r", "w", "V", "xi", "y_max")
"""The vehicle and lane symbols: what the env takes as keyword arguments."""


@dataclass(frozen=True)
class Params:
    """Vehicle, lane, barrier and controller parameters, named as in the paper.

    Units: lengths in m, `V` in m/s, `xi` in s, `gamma` and `gamma_ho` in 1/s, `k_y` and `P_y`
    in 1/m; `mu`, `k_psi` and `P_psi` are dimensionless. The defaults are Table I's. Every field
    is checked when the instance is built (see Raises).

    Attributes:
        l: wheelbase, m (Table I: 2.7).
        l_f: front overhang, ahead of the front axle, m (Table I: 0.9).
        l_r: rear overhang, behind the rear axle, m (Table I: 0.7).
        w: width of the car's bounding box, m (Table I: 1.8).
        V: longitudinal speed, constant, m/s (Table I: 10).
        xi: time constant of the first-order steering lag, s (Table I: 0.3); 0 gives the
            lag-free model (2).
        y_max: half-width of the lane, whose boundaries lie at `y = ±y_max`, m (Table I: 1.75).
        gamma: class-K gain of every CBF condition (8), 1/s (Table I: 1).
        gamma_ho: gain of the HOCBF (28), 1/s (Table I: 1).
        mu: BSCBF parameter of (26), dimensionless (Table I: 1).
        k_y: gain on `y_R` of the BSCBF virtual controller (26), 1/m (Table I: 0.8).
        k_psi: gain on `psi` of the BSCBF virtual controller (26), dimensionless (Table I: 2).
        P_y: gain on `y_R` of the nominal controller (4), 1/m (Table I: 0.007).
        P_psi: gain on `psi` of the nominal controller (4), dimensionless (Table I: 0.27).

    Raises:
        TypeError: a field is not a real number (a bool or a string is not).
        ValueError: a field is not finite, is out of its range (`RANGES`; `xi` is 0 or at
            least `MIN_LAG`), or the geometry is impossible: `l_f < l`, `l_r < l`,
            `l + l_f > l_r` and `w < 2 y_max` must hold. The message names the field, its value
            and the rule it breaks.
    """

    l: float = 2.7  # wheelbase
    l_f: float = 0.9  # front overhang
    l_r: float = 0.7  # rear overhang
    w: float = 1.8  # width
    V: float = 10.0  # longitudinal speed
    xi: float = 0.3  # first-order steering lag; 0 gives the lag-free model (2)
    y_max: float = 1.75  # lane boundaries at y = +-y_max
    gamma: float = 1.0  # class-K gain of every CBF condition (8)
    gamma_ho: float = 1.0  # HOCBF gain in (28)
    mu: float = 1.0  # BSCBF parameter in (26)
    k_y: float = 0.8  # BSCBF virtual-controller gains in (26)
    k_psi: float = 2.0
    P_y: float = 0.007  # nominal controller gains in (4)
    P_psi: float = 0.27

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, real_number(f.name, getattr(self, f.name)))
        for name, (low, high, unit) in RANGES.items():
            value = getattr(self, name)
            if name == "xi":
                rule = f"must be 0 (the lag-free model (2)) or >= {MIN_LAG:g} s"
                _require(self, name, value == 0 or value >= MIN_LAG, rule)
            else:
                _require(self, name, value > low, f"must be > {low:g} {unit}".rstrip())
            _require(self, name, value <= high, f"must be <= {high:g} {unit}".rstrip())
        _require(self, "l_f", self.l_f < self.l, f"must be < l={self.l}")
        _require(self, "l_r", self.l_r < self.l, f"must be < l={self.l}")
        _require(self, "l_r", self.l + self.l_f > self.l_r, "must satisfy l + l_f > l_r")
        _require(self, "w", self.w < 2 * self.y_max, f"must be < 2*y_max={2 * self.y_max}")
        object.__setattr__(self, "_hash", hash(tuple(getattr(self, f.name) for f in fields(self))))

    def __hash__(self) -> int:
        # Cached: the dynamics and filters look their matrices up by (params, dt) every step.
        return self._hash  # type: ignore[attr-defined]

    @cached_property
    def lane_cbf_coefficients(self) -> tuple[float, float, float, float]:
        """`(a, b, c, d)` of the lane CBF (13)-(14), with `b` corrected (docs/erratum.md).

        The paper prints `b = -2(l + l_f + l_r)/K`; the bumper-corner geometry and the proof's
        (33) need `l + l_f - l_r`, which is what this returns. With `K = (l + l_f)^2 + l_r^2`
        (m^2): `a = -1`, `b = -2(l + l_f - l_r)/K` (1/m), `c = -2/K` (1/m^2) and
        `d = (2 y_max - w)^2/(4K)`, so that `h` is dimensionless.
        """
        front = self.l + self.l_f
        K = front**2 + self.l_r**2
        a = -1.0
        b = -2.0 * (front - self.l_r) / K
        c = -2.0 / K
        d = (2.0 * self.y_max - self.w) ** 2 / (4.0 * K)
        return a, b, c, d

    @cached_property
    def _memo(self) -> dict[Hashable, Any]:
        return {}

    def derived(self, key: Hashable, compute: Callable[..., T], *args: Any) -> T:
        """`compute(*args)`, once per key for these parameters: the constants of one control
        period (its exact discretisation, the sampled filter's hold), which every step looks up.

        A dict on the instance, because a cache keyed by `(params, dt)` would hash all 14
        fields at every step; `compute` takes arguments so that callers need no closure.

        Args:
            key: what the value is of, e.g. `("hold", barrier, dt)`; hashable.
            compute: the function that computes it, called only the first time `key` is seen.
            *args: the arguments of `compute`.

        Returns:
            The value `compute(*args)` returned for `key`, the same object at every call.
        """
        memo = self._memo
        try:
            return memo[key]
        except KeyError:
            value = memo[key] = compute(*args)
            return value

    @cached_property
    def box_extent(self) -> tuple[float, float, float]:
        """`((A - B)/2, (A + B)/2, w/2)`, m, with the box reaching `A = l + l_f` ahead of the rear
        axle and `B = l_r` behind it: the lateral extent of the box is centred on
        `y_R + (A - B)/2 sin(psi)` and has half-width `(A + B)/2 |sin(psi)| + w/2 |cos(psi)|`.
        """
        ahead, behind = self.l + self.l_f, self.l_r
        return (ahead - behind) / 2.0, (ahead + behind) / 2.0, self.w / 2.0


ParamsRecord: Any = namedtuple(  # type: ignore[misc]  # its fields follow Params
    "ParamsRecord", [*(f.name for f in fields(Params)), "lane_cbf_coefficients", "box_extent"]
)
"""[Params][lanekeep_env.core.params.Params] as plain values: the fields and the two derived
tuples the math reads. numba sees a Params so (`lanekeep_env.compiled`), and a randomised vector
env its cars, with an `(N,)` array in each place (`lanekeep_env.plant.stacked`)."""

MIN_LAG = 1e-6
"""The shortest lag other than 0, in s: BSCBF and HOCBF divide by it."""
MIN_GAIN = 1e-6
"""The smallest gain: BSCBF divides by `mu`, and a gain of 1e-300 overflows."""
RANGES: dict[str, tuple[float, float, str]] = {
    "l": (0.1, 100.0, "m"),  # a wheelbase of 10 cm would make V / l overflow-prone nonsense
    **{name: (0.0, 100.0, "m") for name in ("l_f", "l_r", "w", "y_max")},
    "V": (0.1, 100.0, "m/s"),
    "xi": (MIN_LAG, 10.0, "s"),
    **{name: (MIN_GAIN, 1e3, "1/s") for name in ("gamma", "gamma_ho")},
    **{name: (MIN_GAIN, 1e3, "") for name in ("mu", "k_y", "k_psi")},
}
"""`(low, high, unit)` of each parameter that has a physical range: `low < value <= high`
(`xi`: 0, or `low <= xi <= high`). Beyond them the model means nothing (a car 100 m long,
360 km/h, a lag of 10 s) and products such as `V**2 psi e / l` can overflow. `k_y` and
`k_psi` must be positive for the virtual controller of (26) to steer towards the centre.
`P_y` and `P_psi` are the nominal controller's own business: any finite value."""


def _require(params: Params, name: str, ok: bool, rule: str) -> None:
    if not ok:
        raise ValueError(f"{name}={getattr(params, name)!r}: {rule}")
