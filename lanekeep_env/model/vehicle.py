"""The car as it is, not as the filters model it: the dynamic single-track model, and the linear
time-invariant form that the plant options propagate exactly.

The dynamic single-track ("bicycle") model with linear tyres adds two states to model (3): ``v``,
the lateral velocity of the centre of gravity in the car's frame (m/s), and ``r``, the yaw rate
(rad/s). With the centre of gravity ``a = l - b`` behind the front axle and ``b`` ahead of the
rear one, slip angles ``alpha_f = e - (v + a r)/V`` and ``alpha_r = -(v - b r)/V`` and axle
forces ``F = C alpha`` (Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012, eq.
(2.31) and Sec. 3.2)::

    dy_R/dt = V psi + v - b r            (the rear axle's lateral velocity is v - b r)
    dpsi/dt = r
    de/dt   = (u - e) / xi               (the same lag as (3))
    m (dv/dt + V r) = F_f + F_r
    I_z dr/dt       = a F_f - b F_r

The steering enters the front slip as ``e = tan(delta)``, the small-angle convention of (3):
as the cornering stiffnesses grow, the slip angles vanish, ``v -> b r`` and ``r -> V e / l``,
which is model (3) exactly (``tests/test_plant.py`` checks the limit).

The default car is Rajamani's passenger car (Sec. 3.2, p. 52): ``m = 1573`` kg,
``I_z = 2873`` kg m², the centre of gravity ``b = 1.58`` m ahead of the rear axle (``a = 1.1`` m
there, on a wheelbase of 2.68 m; here ``a = l - b``, 1.12 m on the env's 2.7 m), and cornering
stiffnesses of 80 000 N/rad per tyre, ``C_f = C_r = 160 000`` N/rad per axle. ``"wet"`` halves
both: with linear tyres a road's lower friction can only show as a lower stiffness, a common
simplification that scales the stiffness with the friction coefficient (mu = 0.5 against 1).

Every function takes scalars, or ``(N,)`` arrays of per-car values (a randomised vector env).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.checks import in_range
from lanekeep_env.core.linalg import TAYLOR_TERMS as TAYLOR_TERMS  # re-exported
from lanekeep_env.core.linalg import discretise as discretise  # re-exported
from lanekeep_env.core.linalg import expm as expm  # re-exported

Array = NDArray[np.float64]
CHANNELS = ("lateral_velocity", "yaw_rate")
"""Where a disturbance enters: ``dy_R/dt`` (m/s, a crosswind's drift) or ``dpsi/dt`` (rad/s)."""
CRITICAL_SHARE = 0.9
"""An oversteering car is refused from this share of its critical speed on: there its steady
yaw gain is over 5 times model (3)'s (``1 / (1 - 0.9^2)``), and an episode's chassis, which
starts in steady cornering, would start sliding at many g."""


@dataclass(frozen=True)
class Tyres:
    """The dynamic model's car beyond `Params`: ``mass`` (kg),
    ``yaw_inertia`` (kg m²), ``cg_to_rear`` (m, the centre of gravity ahead of the rear axle,
    below the wheelbase) and the axle cornering stiffnesses ``C_f``, ``C_r`` (N/rad)."""

    mass: float = 1573.0
    yaw_inertia: float = 2873.0
    cg_to_rear: float = 1.58
    C_f: float = 160_000.0
    C_r: float = 160_000.0

    def __post_init__(self) -> None:
        for f in fields(self):
            low, high, unit = TYRE_RANGES[f.name]
            object.__setattr__(
                self, f.name, in_range(f.name, getattr(self, f.name), low, high, unit)
            )


TYRE_RANGES = {
    "mass": (1.0, 1e5, "kg"),
    "yaw_inertia": (1.0, 1e6, "kg m^2"),
    "cg_to_rear": (0.0, 100.0, "m"),
    "C_f": (1e2, 1e12, "N/rad"),
    "C_r": (1e2, 1e12, "N/rad"),
}
"""``(low, high, unit)``: ``low < value <= high``. A stiffness of 1e12 N/rad is the kinematic
limit for every practical purpose; below 100 N/rad a car would not turn."""
TYRES = {"dry": Tyres(), "wet": Tyres(C_f=80_000.0, C_r=80_000.0)}
"""The named cars of ``tyres=``: dry and wet road."""


def tyres_of(tyres: object) -> Tyres:
    """``tyres=`` as the env and the filters take it (None: dry, ``"dry"``, ``"wet"``, a dict
    of `Tyres`' fields or a `Tyres`) as a `Tyres`; a TypeError or ValueError naming what is
    wrong."""
    if tyres is None:
        return TYRES["dry"]
    if isinstance(tyres, str):
        if tyres not in TYRES:
            raise ValueError(
                f"tyres={tyres!r}: must be one of {tuple(TYRES)}, a dict of Tyres' fields "
                f"({', '.join(TYRE_RANGES)}) or a Tyres"
            )
        return TYRES[tyres]
    if isinstance(tyres, Mapping):
        checks.known_names("tyres", tyres, {"Tyres' fields": tuple(TYRE_RANGES)})
        return Tyres(**tyres)
    if not isinstance(tyres, Tyres):
        raise TypeError(f"tyres={tyres!r}: must be 'dry', 'wet', a dict or a Tyres")
    return tyres


def state_size(tyres: Tyres | None) -> int:
    """3 for model (3), 5 for the dynamic model: ``[y_R, psi, e]`` then ``[v, r]``."""
    return 3 if tyres is None else 5


def continuous_model(p: Any, tyres: Any, channel: str) -> tuple[Array, Array]:
    """``(A, B)`` of ``dz/dt = A z + B [u, d]`` with ``d`` the disturbance on ``channel``:
    ``(..., n, n)`` and ``(..., n, 2)``, a leading axis for per-car values. ``tyres=None`` is
    model (3); a lag of 0 leaves ``e`` constant (the step sets it to ``u`` first)."""
    V, l, xi = (np.asarray(x, dtype=np.float64) for x in (p.V, p.l, p.xi))
    n = state_size(tyres)
    lead = np.broadcast_shapes(V.shape, l.shape, xi.shape, *_tyre_shapes(tyres))
    A, B = np.zeros((*lead, n, n)), np.zeros((*lead, n, 2))
    lagged = xi > 0
    inverse_lag = np.divide(1.0, xi, out=np.zeros_like(xi), where=lagged)
    A[..., 0, 1] = V
    A[..., 2, 2], B[..., 2, 0] = -inverse_lag, inverse_lag
    B[..., CHANNELS.index(channel), 1] = 1.0  # the disturbance adds to dy_R/dt or dpsi/dt
    if tyres is None:
        A[..., 1, 2] = V / l
        return A, B
    m, inertia, b = tyres.mass, tyres.yaw_inertia, tyres.cg_to_rear
    a, C_f, C_r = l - b, tyres.C_f, tyres.C_r
    A[..., 0, 3], A[..., 0, 4], A[..., 1, 4] = 1.0, -b, 1.0
    A[..., 3, 2], A[..., 4, 2] = C_f / m, a * C_f / inertia
    A[..., 3, 3] = -(C_f + C_r) / (m * V)
    A[..., 3, 4] = (b * C_r - a * C_f) / (m * V) - V
    A[..., 4, 3] = (b * C_r - a * C_f) / (inertia * V)
    A[..., 4, 4] = -(a * a * C_f + b * b * C_r) / (inertia * V)
    return A, B


def _tyre_shapes(tyres: Any) -> list[tuple[int, ...]]:
    if tyres is None:
        return []
    return [np.shape(getattr(tyres, f.name)) for f in fields(Tyres)]


def critical_speed(p: Any, tyres: Tyres) -> float:
    """The speed (m/s) at which an oversteering car's steady cornering turns unstable
    (Rajamani, Sec. 3.5): ``l sqrt(C_f C_r / (m (a C_f - b C_r)))``; infinite for a car that
    understeers or is neutral, as Rajamani's car (``b C_r > a C_f``) does."""
    b = tyres.cg_to_rear
    a = p.l - b
    excess = a * tyres.C_f - b * tyres.C_r
    if excess <= 0:
        return float("inf")
    return float(p.l * np.sqrt(tyres.C_f * tyres.C_r / (tyres.mass * excess)))


def steady_chassis(e: Any, p: Any, tyres: Any) -> tuple[Any, Any]:
    """``(v, r)`` of steady cornering at a held steering ``e``: where an episode's chassis
    starts, as a car that has been steering so for a while. Tends to ``(b V e / l, V e / l)``,
    the kinematic model's, as the stiffnesses grow."""
    A = continuous_model(p, tyres, CHANNELS[0])[0]
    chassis = A[..., 3:, 3:]
    drive = A[..., 3:, 2] * np.asarray(e, dtype=np.float64)[..., None]  # e's pull on (v, r)
    v, r = np.moveaxis(np.linalg.solve(chassis, -drive[..., None])[..., 0], -1, 0)
    return v, r
