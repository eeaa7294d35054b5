"""The exact corner test on a curved road for one car: its margin, with the Newton iteration
run only for the corners that can be the farthest from the centre line.

`lanekeep_env.model.curved.road_margin` finds every corner's offset: in closed form where the
corner's foot point lies on the arc or straight around the car (`curved.on_the_arc`), by
`curved.foot_point`'s Newton iteration on power series where a clothoid is within reach,
which costs several times as much. The margin needs only the largest ``|offset|``, and a cheap upper
bound on a corner's ``|offset|`` shows when that corner cannot be it.

**The bound.** In the frame of the road's tangent at the car's ``s``, let ``A`` be the circle
of the curvature ``kappa(s)`` there and ``C`` the centre line, both by arc length ``tau`` from
the origin. Where ``|dkappa/ds| <= S`` on ``[s - r, s + r]``, their tangents' angles differ by
at most ``S tau^2 / 2`` and the curves by ``|C(tau) - A(tau)| <= S |tau|^3 / 6`` for
``|tau| <= r``. A corner ``q`` on the near side of the circle's centre has its foot point on
``A`` at ``sigma_A``, ``|sigma_A| <= |q_x| / (1 - kappa(s) q_y)`` (`curved.on_the_arc`), and
``|q - A(sigma_A)|`` is ``|arc_offset(q, kappa(s))|``. So the distance from ``q`` to ``C`` is at
most ``|arc_offset| + S |sigma_A|^3 / 6``: `corner_bound`. The offset Newton's method finds is
that distance where its foot point is the nearest point of the centre line. That is an
assumption, not proven here: two Newton steps from ``sigma = q_x`` can stop at a farther
stationary point or diverge for a corner metres out on a 5 m radius, where Newton's offset
exceeds the true distance (an adversarial search found such corners only far out of the lane).

`road_margin_of` takes the exact corners first, then runs Newton for the corner of the largest
bound, then for each other corner whose bound is not below the largest offset found. It skips
a corner only while that offset is at most ``y_max``: a skipped corner is then in the lane
(its true distance is below its bound), and a car out of the lane has every corner computed.
Where Newton finds the nearest point the margin is the same bit for bit as with Newton for
every corner (tested on the named roads, a hairpin and random roads), with Newton for about
one corner in four of those it ran for before, on cars spread along the named curve.
"""

from __future__ import annotations

import math

import numpy as np

from lanekeep_env import road
from lanekeep_env.core.ops import Components
from lanekeep_env.core.params import Params
from lanekeep_env.model import curved

SLACK = 1e-9
"""How far (m) below the largest offset found a corner's bound must lie for its Newton
iteration to be skipped: round-off in the bound cannot skip a corner that ties."""


def road_margin_of(
    state: Components, s: float, p: Params, grid: np.ndarray, table: np.ndarray
) -> float:
    """`curved.road_margin` for one car, corner by corner: the twin that compiled code runs.
    Newton's iteration runs only for the corners whose `corner_bound` can reach the largest
    offset (see the module's doc)."""
    y, psi = float(state[0]), float(state[1])
    cos_psi, sin_psi = math.cos(psi), math.sin(psi)
    kappa, low, high = road.constant_stretch(grid, table, s)
    box = curved.corners(p)
    worst, top, top_bound = 0.0, -1, -math.inf
    bend, slope = 0.0, -1.0  # looked up at the first corner off the arc (half the cars have none)
    for c in range(4):  # the corners on an arc or a straight are exact; find the top bound
        qx, qy = curved.corner_point(box[c][0], box[c][1], y, cos_psi, sin_psi)
        if curved.on_the_arc(qx, qy, s, kappa, low, high):
            worst = max(worst, abs(curved.arc_offset(qx, qy, kappa)))
        else:
            if slope < 0.0:
                bend = float(road.curvature_of(grid, table, s))
                slope = _slope_near(grid, table, s, y, bend, p)
            bound = corner_bound(qx, qy, bend, slope)
            if bound > top_bound:
                top, top_bound = c, bound
    if top < 0:
        return p.y_max - worst
    for k in range(5):  # the top corner first (k = 0), then the others in turn
        c = top if k == 0 else k - 1
        if k > 0 and c == top:
            continue
        qx, qy = curved.corner_point(box[c][0], box[c][1], y, cos_psi, sin_psi)
        if k > 0 and curved.on_the_arc(qx, qy, s, kappa, low, high):
            continue
        skip = worst <= p.y_max and corner_bound(qx, qy, bend, slope) + SLACK < worst
        if not skip:
            worst = max(worst, abs(curved.foot_point(qx, qy, s, grid, table)[1]))
    return p.y_max - worst


def corner_bound(qx: float, qy: float, bend: float, slope: float) -> float:
    """An upper bound (m) on the distance of the corner ``(qx, qy)`` (in the frame of the
    tangent at ``s``) from a centre line of curvature ``bend`` at ``s`` whose ``|dkappa/ds|``
    is at most ``slope`` within the corner's reach; ``inf`` where the corner is beyond the
    circle's centre. See the module's doc."""
    inward = 1.0 - bend * qy
    if not (inward > 0.0 and slope < math.inf):  # inf * 0 where qx = 0 would be nan
        return math.inf
    reach = abs(qx) / inward
    return abs(curved.arc_offset(qx, qy, bend)) + slope * reach * reach * reach / 6.0


def _slope_near(
    grid: np.ndarray, table: np.ndarray, s: float, y: float, bend: float, p: Params
) -> float:
    """The largest ``|dkappa/ds|`` (1/m^2) within every corner's reach of ``s``, at most
    ``r / (1 - |kappa(s)| (|y| + r))`` with ``r`` the corners' distance from the rear axle
    (``inf`` where that is not positive: no corner is then skipped)."""
    radius = math.sqrt((p.l + p.l_f) ** 2 + (p.w / 2.0) ** 2)
    radius = max(radius, math.sqrt(p.l_r**2 + (p.w / 2.0) ** 2))
    inward = 1.0 - abs(bend) * (abs(y) + radius)
    if not inward > 0.0:
        return math.inf
    reach = radius / inward
    return road.slope_within(grid, table, s - reach, s + reach)
