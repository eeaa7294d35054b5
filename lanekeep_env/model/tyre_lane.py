"""A lane CBF for the lag-free dynamic single-track model, built as a Lyapunov level set.

The car with linear tyres (`lanekeep_env.model.vehicle`) without its lag is the linear plant
``dx/dt = A x + B e`` in ``x = (y_R, psi, v, r)``. Its lane CBF here is

    h(x) = d - x^T X x,

with ``X`` the stabilising solution of the Riccati equation of the lane-keeping cost
``integral of x^T W x + rho e^2`` (``W = diag(LANE_WEIGHTS)``, ``rho = STEER_WEIGHT``) and
``d`` the largest level whose ellipsoid keeps every corner of the box in the lane and asks at
most ``u_max`` of the feedback ``e = -K x``, ``K = B^T X / rho``:

* **Valid.** Along ``e = -K x``, ``d(x^T X x)/dt = -x^T (W + rho K^T K) x <= 0`` (the Riccati
  equation), so ``dh/dt >= 0 >= -gamma h`` on the set with an admissible input; in particular
  wherever ``L_g h = -2 x^T X B = 0`` the drift alone gives ``L_f h = x^T W x >= 0``.
* **Within the steering limit.** ``max |K x|`` over the ellipsoid is ``sqrt(d K X^-1 K^T)``;
  ``d`` keeps it at most ``u_max``.
* **Every corner in the lane (exact geometry).** The corners lie at ``y_R + s sin(psi) +-
  (w/2) cos(psi)``, ``s`` in ``{l + l_f, -l_r}``. With ``|sin psi - psi| <= |psi|^3/6`` and
  ``cos psi <= 1`` they are in while ``|y_R + s psi| <= y_max - w/2 - |s| psi_bar^3/6`` and
  ``|psi| <= psi_bar``; each is a linear bound, whose maximum over the ellipsoid is
  ``sqrt(d c^T X^-1 c)``. ``d`` is the largest level that meets them (`level`).

The paper's own route to (13) fits an ellipse to the box's two corner constraints on model (3)
alone; it leaves the chassis states out, and nothing in it keeps the input that renders the set
invariant within the steering limit once tyres delay the yaw. A Lyapunov level set is valid by
construction for any stabilisable linear car, and its three bounds are closed forms (docs/
linear_plants.md, "A lane CBF for the tyre model").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core.params import Params
from lanekeep_env.model import vehicle
from lanekeep_env.model.linear import LinearPlant, Matrix, QuadraticBarrier
from lanekeep_env.model.linear_filter import QuadraticFilter, bscbf_filter, lccbf_filter

LANE_WEIGHTS = (1.0, 3.0, 0.1, 0.3)
"""``W``'s diagonal on ``(y_R, psi, v, r)``, in 1/m², 1/rad², s²/m² and s²/rad². Picked from a
grid (``psi`` 3 to 30, ``v`` 0.03 to 0.3, ``r`` 0.3 to 3, the steering 3 to 30) as the choice
whose S_lc ∩ S~ on the steady-chassis slice is largest at its worst of 10, 20 and 30 m/s, dry
and wet: 23 to 37% of the volume of model (3)'s set at the same speed. Weights on ``(y_R,
psi)`` alone give an ellipsoid long in ``v`` and ``r`` whose slice there is 1 to 5% of it."""
STEER_WEIGHT = 3.0
"""``rho``, the weight of ``e^2`` (dimensionless ``e = tan(delta)``)."""
CHASSIS = (0, 1, 3, 4)
"""Where ``x = (y_R, psi, v, r)`` sits in the env's state order ``(y_R, psi, e, v, r)``."""


def chassis_plant(p: Params, tyres: vehicle.Tyres) -> LinearPlant:
    """The car of `lanekeep_env.model.vehicle.continuous_model` as ``dx/dt = A x + B e`` in
    ``x = (y_R, psi, v, r)``, with its lag ``p.xi``; a ValueError for a lag of 0 (nothing to
    compensate), a centre of gravity beyond the axles, or a car too near its critical speed
    (`vehicle.CRITICAL_SHARE`)."""
    if not tyres.cg_to_rear < p.l:
        raise ValueError(
            f"cg_to_rear={tyres.cg_to_rear}: must be < l={p.l}, the centre of gravity between "
            "the axles"
        )
    limit = vehicle.critical_speed(p, tyres)
    if vehicle.CRITICAL_SHARE * limit <= p.V:
        raise ValueError(
            f"V={p.V}: this car oversteers, and from {vehicle.CRITICAL_SHARE:.0%} of its "
            f"critical speed {limit:.3g} m/s its chassis is too near unstable for the "
            "tyre-model filter"
        )
    A, _ = vehicle.continuous_model(p, tyres, vehicle.CHANNELS[0])
    rows = list(CHASSIS)
    return LinearPlant(A[np.ix_(rows, rows)], A[rows, 2], p.xi)


def riccati(A: Matrix, B: Matrix, W: Matrix, rho: float) -> Matrix:
    """The stabilising ``X`` of ``A^T X + X A - X B B^T X / rho + W = 0``, from the stable
    invariant subspace of the Hamiltonian (numpy has no ``solve_continuous_are``)."""
    n = A.shape[0]
    hamiltonian = np.block([[A, -np.outer(B, B) / rho], [-W, -A.T]])
    values, vectors = np.linalg.eig(hamiltonian)
    stable = vectors[:, values.real < 0.0]
    # n stable eigenvalues, and a stable subspace that is a graph over x (an invertible upper
    # block): both fail for a mode the input cannot reach.
    if stable.shape[1] != n or np.linalg.cond(stable[:n]) > 1e12:
        raise ValueError("the lane-keeping Riccati equation has no stabilising solution")
    X = np.real(stable[n:] @ np.linalg.inv(stable[:n]))
    return (X + X.T) / 2.0


@dataclass(frozen=True)
class TyreLaneCBF:
    """``h(x) = d - x^T X x`` (`barrier`), the feedback ``e = -K x`` (`gain`) that renders its
    set invariant, and the level ``d`` (`level`)."""

    barrier: QuadraticBarrier
    gain: Matrix
    level: float


def corner_bounds(X: Matrix, p: Params, level: float) -> list[float]:
    """The largest level each corner bound allows, given the level that fixes ``psi_bar``."""
    inverse = np.linalg.inv(X)
    psi_bar = math.sqrt(level * inverse[1, 1])
    bounds = []
    for reach in (p.l + p.l_f, -p.l_r):
        direction = np.array([1.0, reach, 0.0, 0.0])
        room = p.y_max - p.w / 2.0 - abs(reach) * psi_bar**3 / 6.0
        bounds.append(room**2 / float(direction @ inverse @ direction) if room > 0 else 0.0)
    return bounds


def level(X: Matrix, K: Matrix, p: Params, u_max: float) -> float:
    """The largest ``d`` within the steering limit whose own ``psi_bar`` meets the corner
    bounds: ``min(bounds(d)) - d`` falls as ``d`` grows, so bisection finds it; the lower end
    is returned, which meets them."""
    low, high = 0.0, u_max**2 / float(K @ np.linalg.inv(X) @ K)
    if high <= min(corner_bounds(X, p, high)):
        return high
    for _ in range(100):
        middle = (low + high) / 2.0
        low, high = (middle, high) if middle <= min(corner_bounds(X, p, middle)) else (low, middle)
    return low


def tyre_lane_cbf(
    p: Params,
    tyres: vehicle.Tyres,
    u_max: float,
    weights: tuple[float, ...] = LANE_WEIGHTS,
    rho: float = STEER_WEIGHT,
) -> TyreLaneCBF:
    """The lane CBF of the tyre car ``(p, tyres)`` without its lag, for ``|e| <= u_max``, of
    the Riccati weights ``weights`` (on ``x``) and ``rho`` (on ``e``)."""
    plant = chassis_plant(p, tyres)
    X = riccati(plant.A, plant.B, np.diag(weights), rho)
    K = plant.B @ X / rho
    d = level(X, K, p, u_max)
    if not d > 0.0:
        raise ValueError(
            f"y_max={p.y_max}, w={p.w}: the lane leaves the tyre-model filter no room for the box"
        )
    return TyreLaneCBF(QuadraticBarrier(-X, np.zeros(4), d), K, d)


TYRE_BARRIERS = ("lccbf", "bscbf")
"""The filters built on the tyre model: the lag-compensating CBF and the backstepping CBF with
the lane CBF's feedback ``e = -K x`` as its virtual controller."""
LAG_INDEX = 2
"""``e``'s place in the env's state order ``(y_R, psi, e, v, r)``."""


def tyre_model_filter(
    barrier: str,
    p: Params,
    tyres: vehicle.Tyres,
    u_max: float,
    dt: float | None,
    lane: TyreLaneCBF | None = None,
) -> QuadraticFilter:
    """The filter on ``barrier`` (one of `TYRE_BARRIERS`) designed on the tyre car ``(p,
    tyres)`` with its lag ``p.xi``, gains ``p.gamma`` (and ``p.mu``), over a hold of ``dt``
    (None: continuous), reading states ``(y_R, psi, e, v, r)``; on the lane CBF ``lane``,
    `lane_cbf_of` the car's by default."""
    lane = lane_cbf_of(p, tyres, u_max) if lane is None else lane
    A, B = vehicle.continuous_model(p, tyres, vehicle.CHANNELS[0])
    args: dict[str, Any] = {"gamma": p.gamma, "u_max": u_max, "dt": dt}
    if barrier == "lccbf":
        return lccbf_filter(A, B[:, 0], LAG_INDEX, p.xi, lane.barrier, **args)
    if barrier == "bscbf":
        return bscbf_filter(A, B[:, 0], LAG_INDEX, lane.barrier, lane.gain, p.mu, **args)
    raise ValueError(f"barrier={barrier!r}: the tyre model has {TYRE_BARRIERS}")


def lane_cbf_of(p: Params, tyres: vehicle.Tyres, u_max: float) -> TyreLaneCBF:
    """`tyre_lane_cbf`, once per car, tyres and steering limit (memoised on ``p``)."""
    return p.derived(("tyre lane cbf", tyres, u_max), tyre_lane_cbf, p, tyres, u_max)


def with_steady_chassis(states: ArrayLike, p: Params, tyres: vehicle.Tyres) -> Matrix:
    """``(N, 5)`` states ``(y_R, psi, e, v, r)`` of ``(N, 3)`` ones, the chassis in steady
    cornering at ``e``: where the env starts an episode of the dynamic car."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    v, r = vehicle.steady_chassis(states[:, 2], p, tyres)
    return np.column_stack([states, v, r])


def in_own_set(
    init_set: str,
    states: ArrayLike,
    p: Params,
    tyres: vehicle.Tyres,
    u_max: float,
    lane: TyreLaneCBF | None = None,
    floor: float = 0.0,
) -> NDArray[np.bool_]:
    """Whether each start ``(N, 3)``, with its chassis in steady cornering, lies in the set of
    the tyre filter ``init_set`` (one of `TYRE_BARRIERS`): ``S_lc ∩ S~`` (``h(x^) >= 0`` and
    ``h(x) >= 0``) for ``"lccbf"``, ``S_bs`` for ``"bscbf"``; on the lane CBF ``lane``, the
    car's (memoised) by default; with the barriers at least ``floor`` instead of 0 (the
    robust LCCBF's set: `tyre_instants.lccbf_buffer`)."""
    z = with_steady_chassis(states, p, tyres)
    if lane is None:
        lane = lane_cbf_of(p, tyres, u_max)
        key = ("tyre filter", init_set, tyres, u_max)
        own = p.derived(key, tyre_model_filter, init_set, p, tyres, u_max, None)
    else:
        own = tyre_model_filter(init_set, p, tyres, u_max, None, lane)
    inside = np.asarray(own.value(z)) >= floor
    if init_set == "lccbf":
        inside &= lane.barrier.value(z[:, list(CHASSIS)]) >= floor
    return inside


def sampling_box(p: Params, tyres: vehicle.Tyres, u_max: float) -> Matrix:
    """Half-widths in ``(y_R, psi, e)`` of a box that holds the tyre filter's set."""
    lane = lane_cbf_of(p, tyres, u_max)
    extents = np.sqrt(lane.level * np.diag(np.linalg.inv(-lane.barrier.Q)))
    return np.array([extents[0], extents[1], u_max])


def check_tyre_design(
    who: str, barrier: str, overrides: Mapping[str, Any], road_curvature: float
) -> None:
    """A ValueError for what the tyre-model filter does not take: a barrier other than
    `TYRE_BARRIERS`, a curved road (its feedforward is model (3)'s), or the virtual-controller
    gains ``k_y, k_psi`` of BSCBF, whose virtual controller here is the lane CBF's ``-K x``."""
    if barrier not in TYRE_BARRIERS:
        raise ValueError(
            f"{who}: the tyre model has the filters {TYRE_BARRIERS}; {barrier} is designed on "
            "model (3) only (model='linear')"
        )
    if road_curvature:
        raise ValueError(
            f"{who}: the tyre-model filter is built for the straight road; on a curved road "
            "use model='linear'"
        )
    gains = sorted({"k_y", "k_psi"} & set(overrides))
    if gains:
        raise ValueError(
            f"{who}: {', '.join(gains)}: the tyre-model BSCBF's virtual controller is the lane "
            "CBF's feedback e = -K x (lanekeep_env.model.tyre_lane), which takes no gains"
        )
