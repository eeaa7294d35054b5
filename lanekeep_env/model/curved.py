"""The lagged car on a curved road, in lane-relative (Frenet) coordinates, as pure functions.

``s`` is the arc length of the rear-axle centre's foot point on the centre line, ``y_R`` its
signed distance from it (left positive), ``psi`` the heading from the road's tangent, ``e`` the
lagged steering. With curvature ``kappa(s)``:

* kinematic model (1): ``ds/dt = V cos(psi) / (1 - kappa y_R)``, ``dy_R/dt = V sin(psi)``,
  ``dpsi/dt = (V/l) e - kappa ds/dt``, ``de/dt = (u - e)/xi``;
* small-angle model (3): ``ds/dt = V``, ``dy_R/dt = V psi``, ``dpsi/dt = (V/l)(e - l kappa)``.

The small-angle model is propagated exactly: the straight road's ``Phi x + Gamma u`` plus the
road's offset (`lanekeep_env.road.hold_offset`). The kinematic model has no closed form on
a curve; ``e`` is still exact and ``(s, y_R, psi)`` are integrated by classical Runge-Kutta in
substeps of at most `SUBSTEP` s. Both take floats or ``(N,)`` arrays.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from lanekeep_env import road
from lanekeep_env.core import ops
from lanekeep_env.core.ops import Components, Scalar, State, unstack
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, lane
from lanekeep_env.road import geometry
from lanekeep_env.road.centerline import Road

SUBSTEP = 0.002
"""The longest Runge-Kutta substep of the kinematic model on a curve, s."""
NEWTON_STEPS = 2
"""The most Newton iterations for a corner's foot point: they start within
``kappa * 4 m * 2 m`` of it and converge quadratically; the offset's error is second order in
the foot point's (``dn/dsigma = 0`` there)."""
STEP_TOL = 1e-8
"""A Newton step (m) this small ends the iteration early, with the offset at the present
iterate: there ``d^2 n / dsigma^2 = kappa (1 - kappa n)``, so the offset is at most about
``|kappa| (1 + |kappa n|) STEP_TOL^2 / 2``, some 1e-17 m, from the one at the foot point."""
NEWTON_FLOOR = 0.25
"""The least ``1 - kappa n`` a Newton step divides by. A corner within 3.75 m of the line on a
radius of 5 m or more never reaches it. Near the centre of curvature, where the foot point is
ill-defined, the step would otherwise blow up."""
FOOT_REACH = 20.0
"""How far (m) from ``s`` Newton's iterate may go. A corner's foot point lies within a few
metres, and within 20 m the series of `lanekeep_env.road.geometry` is exact to rounding
(``|kappa| L <= 4``). Far beyond, it loses every digit."""


def propagate(
    state: State,
    s: Scalar,
    u: Scalar,
    p: Params,
    dt: float,
    model: str,
    rd: Road,
    offset: Callable[[Road, Scalar, float], tuple[Scalar, Scalar]] | None = None,
) -> tuple[Components, Scalar]:
    """``((y_R, psi, e), s)`` one period of ``u`` held later, on road ``rd``; ``offset``
    replaces `lanekeep_env.road.hold_offset` (by its compiled twin, for a batch)."""
    y, psi, e = unstack(state)
    straight = dynamics.advance_linear(dynamics.zoh_coefficients(p, dt), (y, psi, e), u)
    if model == "linear":
        dy, dpsi = (offset or road.hold_offset)(rd, s, p.V * dt)
        return (straight[0] + dy, straight[1] + dpsi, straight[2]), s + p.V * dt
    if model != "kinematic":
        raise ValueError(f"model={model!r}: must be one of {dynamics.MODELS}")
    return _kinematic(y, psi, e, s, u, p, dt, rd, straight[2])


def _kinematic(
    y: Scalar,
    psi: Scalar,
    e: Scalar,
    s: Scalar,
    u: Scalar,
    p: Params,
    dt: float,
    rd: Road,
    e_next: Scalar,
) -> tuple[Components, Scalar]:
    steps = max(1, math.ceil(dt / SUBSTEP - 1e-9))
    h = dt / steps

    def steering(t: float) -> Scalar:  # the exact lagged steering e(t) under the hold
        return u + (e - u) * (math.exp(-t / p.xi) if p.xi > 0 else 0.0)

    def rates(t: float, x: tuple[Scalar, Scalar, Scalar]) -> tuple[Scalar, Scalar, Scalar]:
        si, yi, pi = x
        kappa = road.curvature(rd, si)
        ds = p.V * ops.cos(pi) / (1.0 - kappa * yi)
        return ds, p.V * ops.sin(pi), p.V / p.l * steering(t) - kappa * ds

    x = (s, y, psi)
    for k in range(steps):
        t = k * h
        k1 = rates(t, x)
        k2 = rates(t + h / 2, tuple(a + h / 2 * b for a, b in zip(x, k1, strict=True)))  # type: ignore[arg-type]
        k3 = rates(t + h / 2, tuple(a + h / 2 * b for a, b in zip(x, k2, strict=True)))  # type: ignore[arg-type]
        k4 = rates(t + h, tuple(a + h * b for a, b in zip(x, k3, strict=True)))  # type: ignore[arg-type]
        x = tuple(
            a + h / 6 * (b + 2 * c + 2 * d + f)  # type: ignore[assignment]
            for a, b, c, d, f in zip(x, k1, k2, k3, k4, strict=True)
        )
    return (x[1], x[2], e_next), x[0]


def corner_offsets(y: Any, psi: Any, s: Any, p: Params, rd: Road) -> np.ndarray:
    """The signed distance (m, left positive) of each box corner from the centre line,
    ``(..., 4)``: in closed form where the corner's foot point lies on the arc or straight
    around ``s`` (`arc_offset`), by `foot_point`'s Newton iteration elsewhere."""
    a, b = (np.array(v) for v in zip(*corners(p), strict=True))
    y, psi, s = (np.asarray(v, dtype=np.float64)[..., None] for v in (y, psi, s))
    qx, qy = corner_point(a, b, y, np.cos(psi), np.sin(psi))
    kappa, low, high = road.constant_stretch(rd.s, rd.table, s)
    offsets = arc_offset(qx, qy, kappa)
    on_arc = on_the_arc(qx, qy, s, kappa, low, high)
    cars = ~on_arc.all(axis=-1)
    if cars.any():  # a clothoid within reach: Newton for those cars' other corners
        table = rd.table[cars] if rd.table.ndim == 3 else rd.table
        newton = foot_point(qx[cars], qy[cars], s[cars], rd.s, table)[1]
        offsets[cars] = np.where(on_arc[cars], offsets[cars], newton)
    return offsets


def arc_offset(qx: Any, qy: Any, kappa: Any) -> Any:
    """The signed distance (m, left positive) of the point ``(qx, qy)`` from the circle of
    curvature ``kappa`` through the origin and tangent to the x-axis there (the x-axis itself
    where ``kappa = 0``): the centre line in the frame of its tangent at ``s``, where it is an
    arc. ``(1 - sqrt((kappa qx)^2 + (1 - kappa qy)^2)) / kappa``, written without the
    cancellation as ``kappa -> 0``."""
    square = qx * qx + qy * qy
    return (2.0 * qy - kappa * square) / (1.0 + ops.sqrt(1.0 + kappa * (kappa * square - 2.0 * qy)))


def on_the_arc(qx: Any, qy: Any, s: Any, kappa: Any, low: Any, high: Any) -> Any:
    """Whether `arc_offset` is the offset of the point ``(qx, qy)`` (in the frame of the tangent
    at ``s``) from the road whose curvature is ``kappa`` on ``[low, high]`` around ``s``
    (`lanekeep_env.road.constant_stretch`): the point is on the near side of the circle's centre
    (``1 - kappa qy > 0``), where its foot point on the circle is the one `foot_point` finds, at
    the angle ``theta = atan2(kappa qx, 1 - kappa qy)`` within a quarter turn, and that foot
    point, ``theta / kappa`` along, lies on the stretch: ``|theta| <= |tan(theta)|`` puts it
    at most ``|qx| / (1 - kappa qy)`` ahead or behind."""
    inward = 1.0 - kappa * qy
    reach = ops.absolute(qx) / ops.select(inward > 0.0, inward, 1.0)
    return (inward > 0.0) & (low <= s - reach) & (s + reach <= high)


def corner_frenet(y: Any, psi: Any, s: Any, p: Params, rd: Road) -> tuple[np.ndarray, np.ndarray]:
    """Each box corner's lane coordinates ``(s_c, n_c)``, each ``(..., 4)``: front left, front
    right, rear left, rear right (see `foot_point`). All corners at once, in numpy."""
    a, b = (np.array(v) for v in zip(*corners(p), strict=True))
    y, psi, s = (np.asarray(v, dtype=np.float64)[..., None] for v in (y, psi, s))
    qx, qy = corner_point(a, b, y, np.cos(psi), np.sin(psi))
    return foot_point(qx, qy, s, rd.s, rd.table)


def corners(p: Params) -> tuple[tuple[float, float], ...]:
    """``(ahead, left)`` of each corner from the rear axle, in the car's frame."""
    ahead, behind, half = p.l + p.l_f, p.l_r, p.w / 2.0
    return (ahead, half), (ahead, -half), (-behind, half), (-behind, -half)


def corner_point(a: Any, b: Any, y: Any, cos_psi: Any, sin_psi: Any) -> tuple[Any, Any]:
    """The corner ``(a, b)`` of a car at ``y_R`` with heading ``psi``, in the frame of the road's
    tangent at the rear axle."""
    return a * cos_psi - b * sin_psi, y + a * sin_psi + b * cos_psi


def foot_point(qx: Any, qy: Any, s: Any, grid: np.ndarray, table: np.ndarray) -> tuple[Any, Any]:
    """``(s_c, n_c)`` of a point ``(qx, qy)`` in the frame of the tangent at ``s``: the arc length
    of its foot point on the centre line and its signed distance from it.

    The foot point ``s + sigma`` solves ``(Q - P(sigma)) . T(sigma) = 0`` by Newton's method, with
    ``P``, ``T`` the centre line and its tangent in that frame, summed as power series
    (`lanekeep_env.road.geometry.centre_line`): at most `NEWTON_STEPS` steps, fewer where a
    step is below `STEP_TOL`.
    """
    sigma = qx
    offset, along, kappa = _from_centre(qx, qy, sigma, s, grid, table)
    for _ in range(NEWTON_STEPS):
        step = along / ops.maximum(1.0 - kappa * offset, NEWTON_FLOOR)
        going = ops.short_of(STEP_TOL, ops.absolute(step))  # |step| > STEP_TOL, or NaN
        if not ops.any_true(going):
            break
        # A point that has converged keeps its iterate, and so its offset, bit for bit: a
        # batch gives each point the numbers it gets alone, where the iteration stops.
        sigma = ops.select(going, ops.clip(sigma + step, -FOOT_REACH, FOOT_REACH), sigma)
        offset, along, kappa = _from_centre(qx, qy, sigma, s, grid, table)
    return s + sigma, offset


def _from_centre(
    qx: Any, qy: Any, sigma: Any, s: Any, grid: np.ndarray, table: np.ndarray
) -> tuple[Any, Any, Any]:
    """``(normal, tangential)`` components of ``Q - P(sigma)`` and the curvature there."""
    px, py, cos_phi, sin_phi = geometry.centre_line(grid, table, s, sigma)
    dx, dy = qx - px, qy - py
    kappa = road.curvature_of(grid, table, s + sigma)
    return dy * cos_phi - dx * sin_phi, dx * cos_phi + dy * sin_phi, kappa


def road_margin(state: State, s: Scalar, p: Params, rd: Road) -> Scalar:
    """`lanekeep_env.model.lane.lane_margin` on a curved road: ``y_max`` less the largest
    ``|offset|`` of a corner from the centre line; negative when out."""
    y, psi, _ = unstack(state)
    margin = p.y_max - np.abs(corner_offsets(y, psi, s, p, rd)).max(axis=-1)
    return margin if ops.is_batch(y) else float(margin)


def transition(
    state: State,
    s: Scalar,
    command: Scalar,
    p: Params,
    dt: float,
    model: str,
    u_max: float,
    rd: Road,
    narrowed: Params,
    margin: Callable[..., Scalar] | None = None,
    offset: Callable[[Road, Scalar, float], tuple[Scalar, Scalar]] | None = None,
) -> tuple[lane.Transition, Scalar]:
    """`lanekeep_env.model.lane.transition` on a curved road, and the new ``s``. ``h`` is the
    lane CBF in the lane narrowed for the curve (``narrowed``), the barrier the filters keep;
    ``margin`` replaces `road_margin` and ``offset`` `lanekeep_env.road.hold_offset` (by
    their compiled twins)."""
    state = unstack(state)
    u = ops.clip(command, -u_max, u_max)
    after, s_next = propagate(state, s, u, p, dt, model, rd, offset)
    h = barriers.lane_cbf(after, narrowed)
    out = (margin or road_margin)(after, s_next, p, rd)
    return lane.score(state, after, u, command, p, dt, u_max, h, out), s_next
