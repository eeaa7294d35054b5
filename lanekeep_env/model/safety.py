"""The min-norm safety filter (9), in continuous time (10)-(11) and under a zero-order hold.

Both take floats for one state or `(N,)` arrays for a batch, like the rest of the package.

* `safety_filter` is the paper's closed form (10)-(11). It enforces the CBF condition (8) at the
  sampling instant only, so under a zero-order hold nothing is proven between updates: with the
  command held for `dt` the barrier can dip below zero between them (measured, docs/filters.md).
* `sampled_filter_command` enforces the condition over the whole hold instead:
  `B(x_{k+1}) >= exp(-gamma dt) B(x_k)`, with `x_{k+1}` the exact one-period prediction of the
  filter's linear model, the discrete-time counterpart of `dB/dt >= -gamma B`. Every barrier
  here is a quadratic form in the state and the prediction is affine in `u`, so the condition is
  a quadratic inequality in `u` with a closed-form min-norm solution. As `dt -> 0` it tends
  to (10)-(11). On the filter's model and while it is feasible, `B >= 0` at every update
  follows from `B >= 0` at the start; between updates, h is measured.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from lanekeep_env import road
from lanekeep_env.core import ops
from lanekeep_env.core.ops import Components, Flag, Scalar, State, unstack
from lanekeep_env.core.params import Params
from lanekeep_env.model import dynamics
from lanekeep_env.model.barriers import Barrier, BarrierValue, BarrierWithLie, Method
from lanekeep_env.road.centerline import Array, Road

FEEDFORWARDS = ("full", "curvature", "none")
"""What a filter on a curved road knows of it: curvature and its rate (`full`), the curvature
here as if the road were an arc (`curvature`: no `xi dkappa/dt` term), or nothing."""


class FilterOutput(NamedTuple):
    """What a filter did: the command sent, whether it intervened, whether it was infeasible."""

    u: Scalar
    active: Flag
    singular: Flag


def safety_filter(
    u_d: Scalar, barrier: Barrier, gamma: float, u_max: float, centre: Scalar = 0.0
) -> FilterOutput:
    """The min-norm filter (9) in its closed form (10)-(11), then saturated at
    `|u - centre| <= u_max` (`centre` is nonzero on a curved road, where the filter's input
    is the steering beyond the road's feedforward; see `road_filter_command`).

    (10) keeps `u_d` where it meets `lf + lg u >= -gamma h` and otherwise takes the safe
    command (11), `u_s = -(lf + gamma h) / lg`; at `lg = 0` it keeps `u_d`. `singular`
    marks states where no admissible command meets the condition: `u_s` lies beyond the
    steering limit, or `lg = 0` with `lf + gamma h < 0` (the HOCBF singularity (30)-(31)).
    The saturated command is then the best the car can do.
    """
    slack = barrier.lf + gamma * barrier.h  # dh/dt + gamma h at u = 0
    lg = barrier.lg
    needs_correction = ops.short_of(slack + lg * u_d, 0.0) & (lg != 0)
    u_s = -slack / ops.select(lg == 0, 1.0, lg)  # (11), guarded where (10) does not use it
    u = ops.select(needs_correction, u_s, u_d)
    u_sent = ops.clip(u, centre - u_max, centre + u_max)
    active = u_sent != ops.clip(u_d, centre - u_max, centre + u_max)
    singular = ops.short_of(slack + lg * centre + ops.absolute(lg) * u_max, 0.0)
    return FilterOutput(u_sent, active, singular)


class Quadratic(NamedTuple):
    """`q(u) = a2 u^2 + a1 u + a0`."""

    a2: Scalar
    a1: Scalar
    a0: Scalar


class Hold(NamedTuple):
    """What the sampled filter needs of one hold, fixed by the barrier, `p` and `dt`."""

    zoh: dynamics.ZohCoefficients
    curvature: float  # the u^2 coefficient of the barrier one hold ahead
    decay: float  # exp(-gamma dt), the discrete counterpart of dB/dt >= -gamma B


def hold(value: BarrierValue, p: Params, dt: float) -> Hold:
    """The `Hold` of a barrier (memoised on `p`). The barrier is a quadratic form in the
    state, so its `u^2` coefficient one hold ahead, `Gamma^T H Gamma / 2`, depends on no
    state."""
    return p.derived(("hold", value, dt), _hold, value, p, dt)


def _hold(value: BarrierValue, p: Params, dt: float) -> Hold:
    m = dynamics.zoh_coefficients(p, dt)
    plus, minus = (m.y_u, m.psi_u, m.e_u), (-m.y_u, -m.psi_u, -m.e_u)
    curvature = (value(plus, p) + value(minus, p)) / 2.0 - value((0.0, 0.0, 0.0), p)
    return Hold(m, float(curvature), math.exp(-p.gamma * dt))


def barrier_after_hold(value: BarrierValue, state: State, p: Params, dt: float) -> Quadratic:
    """The barrier one period ahead as a quadratic in the held command `u`.

    The prediction `z + Gamma u` uses the linear model (3) with the filter's parameters `p`,
    exactly discretised; `z = Phi x` is the free response. With the curvature known, two values
    of the barrier fix the quadratic.
    """
    held = hold(value, p, dt)
    z = dynamics.advance_linear(held.zoh, unstack(state), 0.0)
    return _quadratic_at(value, z, p, held)


def _held(z: tuple[Scalar, Scalar, Scalar], u: Scalar, m: dynamics.ZohCoefficients) -> tuple:
    return z[0] + m.y_u * u, z[1] + m.psi_u * u, z[2] + m.e_u * u  # z + Gamma u


def _quadratic_at(
    value: BarrierValue, z: tuple[Scalar, Scalar, Scalar], p: Params, held: Hold
) -> Quadratic:
    a0 = value(z, p)
    a1 = value(_held(z, 1.0, held.zoh), p) - a0 - held.curvature
    return Quadratic(held.curvature, a1, a0)


def nearest_feasible(u_d: Scalar, condition: Quadratic, u_max: float) -> FilterOutput:
    """The min-norm command in `|u| <= u_max` with `condition(u) >= 0`, for a concave
    `condition` (`a2 < 0`, as for every barrier here): the feasible commands then form an
    interval, and `u_d` is clipped into it. `singular` marks states where no admissible
    command is feasible; the admissible command that maximises the condition is then sent.
    """
    a2, a1, a0 = condition
    # a2 is the same for every car (see Hold): one division, then products, in a batch.
    inverse = 1.0 / a2
    vertex = -0.5 * inverse * a1
    best = ops.clip(vertex, -u_max, u_max)
    singular = ops.short_of((a2 * best + a1) * best + a0, 0.0)
    # Feasible: |u - vertex| <= half_width. A negative radicand means singular, so abs() is safe.
    half_width = ops.sqrt(ops.absolute(vertex * vertex - a0 * inverse))
    u_saturated = ops.clip(u_d, -u_max, u_max)
    # Clipping into two overlapping intervals in turn projects onto their intersection.
    u = ops.select(singular, best, ops.clip(u_saturated, vertex - half_width, vertex + half_width))
    return FilterOutput(u, u != u_saturated, singular)


def sampled_filter_command(
    value: BarrierValue, state: State, u_d: Scalar, p: Params, u_max: float, dt: float
) -> tuple[Scalar, FilterOutput]:
    """`(B(x_k), filter output)` for `B(x_{k+1}) >= exp(-gamma dt) B(x_k)` over a hold."""
    return sampled_filter_step(value, unstack(state), u_d, p, u_max, hold(value, p, dt), True)


def sampled_filter_step(
    value: BarrierValue,
    state: tuple[Scalar, Scalar, Scalar],
    u_d: Scalar,
    p: Params,
    u_max: float,
    held: Hold,
    shortcut: bool,
) -> tuple[Scalar, FilterOutput]:
    """`sampled_filter_command` with the hold's constants given: the part that compiles.

    The saturated `u_d` is kept where it meets the condition, and replaced by the nearest
    feasible command where it does not. `shortcut` skips forming the quadratic when every
    command is kept, as most are: worth a branch in Python and numpy, while compiled code passes
    False and computes both sides, so that its loop over the cars has no branch and vectorises.
    """
    z = dynamics.advance_linear(held.zoh, state, 0.0)
    return sampled_filter_from(value, state, z, u_d, p, u_max, held, shortcut)


def sampled_filter_from(
    value: BarrierValue,
    now: tuple[Scalar, Scalar, Scalar],
    z: tuple[Scalar, Scalar, Scalar],
    u_d: Scalar,
    p: Params,
    u_max: float,
    held: Hold,
    shortcut: bool,
) -> tuple[Scalar, FilterOutput]:
    """`sampled_filter_step` given the barrier's state `now` and its prediction one hold
    ahead at `u = 0`, `z`, which the hold's `Gamma u` completes."""
    h_now = value(now, p)
    floor = held.decay * h_now
    u_saturated = ops.clip(u_d, -u_max, u_max)
    rejected = ops.short_of(value(_held(z, u_saturated, held.zoh), p), floor)
    if shortcut and not ops.any_true(rejected):
        return h_now, FilterOutput(u_saturated, rejected, rejected)
    a2, a1, a0 = _quadratic_at(value, z, p, held)
    out = nearest_feasible(u_d, Quadratic(a2, a1, a0 - floor), u_max)
    return h_now, FilterOutput(
        ops.select(rejected, out.u, u_saturated), rejected & out.active, rejected & out.singular
    )


def filter_command(
    method: Method, state: State, u_d: Scalar, p: Params, u_max: float, dt: float | None
) -> tuple[Scalar, FilterOutput]:
    """`(barrier at the state, filter output)`: continuous (10)-(11) if `dt` is None, else
    sampled over a hold of `dt`. `p` holds the filter's model and gains."""
    if dt is None:
        barrier = method.with_lie(state, p)
        return barrier.h, safety_filter(u_d, barrier, p.gamma, u_max)
    return sampled_filter_command(method.value, state, u_d, p, u_max, dt)


def road_filter_command(
    method: Method,
    state: State,
    s: Scalar,
    rd: Road,
    u_d: Scalar,
    p: Params,
    u_max: float,
    dt: float | None,
    feedforward: str = "full",
) -> tuple[Scalar, FilterOutput]:
    """`filter_command` on a curved road, at arc length `s`.

    With `eps = e - l kappa` the steering beyond the curve's own, `(y_R, psi, eps)` of the
    small-angle Frenet model obeys the straight-road model (3) with the input
    `v = u - l kappa - xi l dkappa/dt` (docs/curved_roads.md). That model also drops the factor
    `1/(1 - kappa y_R)` of `ds/dt`, which is fair while `|kappa y_R| << 1`; for the exact
    kinematic car the transformation is not exact. The barrier is evaluated at
    `(y_R, psi, eps)`. The continuous
    filter (10)-(11) filters `v` and sends `u = v + l kappa + xi l dkappa/dt`, with
    `|u| <= u_max` (`singular` when the feedforward leaves no admissible `v`). The sampled
    filter predicts the hold exactly, road included, so it filters `u` itself. `feedforward`
    picks what the filter knows (`FEEDFORWARDS`).
    """
    state = unstack(state)
    if feedforward == "none":
        return filter_command(method, state, u_d, p, u_max, dt)
    full = feedforward == "full"
    if dt is None:
        return continuous_on_road(method.with_lie, state, s, rd.s, rd.table, u_d, p, u_max, full)
    held = hold(method.value, p, dt)
    return sampled_on_road(
        method.value, state, s, rd.s, rd.table, u_d, p, u_max, held, dt, full, True
    )


def continuous_on_road(
    with_lie: BarrierWithLie,
    state: Components,
    s: Scalar,
    grid: Array,
    table: Array,
    u_d: Scalar,
    p: Params,
    u_max: float,
    with_rate: bool,
) -> tuple[Scalar, FilterOutput]:
    """(10)-(11) at `(y_R, psi, e - l kappa)` on `v`; `with_rate` adds the xi term."""
    kappa, slope = road.curvature_of(grid, table, s), road.curvature_slope_of(grid, table, s)
    return continuous_on_road_at(with_lie, state, kappa, slope, u_d, p, u_max, with_rate)


def continuous_on_road_at(
    with_lie: BarrierWithLie,
    state: Components,
    kappa: Scalar,
    slope: Scalar,
    u_d: Scalar,
    p: Params,
    u_max: float,
    with_rate: bool,
) -> tuple[Scalar, FilterOutput]:
    """`continuous_on_road` given the road's curvature and its slope at the car."""
    y, psi, e = state
    rate = p.V * slope if with_rate else 0.0 * kappa
    ahead = p.l * kappa + p.xi * p.l * rate
    barrier = with_lie((y, psi, e - p.l * kappa), p)
    u_nominal = ops.clip(u_d, -u_max, u_max)
    out = safety_filter(u_nominal - ahead, barrier, p.gamma, u_max, -ahead)
    return barrier.h, FilterOutput(out.u + ahead, out.active, out.singular)


def sampled_on_road(
    value: BarrierValue,
    state: Components,
    s: Scalar,
    grid: Array,
    table: Array,
    u_d: Scalar,
    p: Params,
    u_max: float,
    held: Hold,
    dt: float,
    with_rate: bool,
    shortcut: bool,
) -> tuple[Scalar, FilterOutput]:
    """The sampled filter at `(y_R, psi, e - l kappa)`, predicting the hold with the road's
    offset; without `with_rate` the road is taken for an arc of the curvature here."""
    kappa, travel = road.curvature_of(grid, table, s), p.V * dt
    if with_rate:
        dy, dpsi = road.hold_offset_of(grid, table, s, travel)
        kappa_next = road.curvature_of(grid, table, s + travel)
    else:
        dy, dpsi, kappa_next = 0.0 * kappa, 0.0 * kappa, kappa  # not read
    ahead = (kappa, dy, dpsi, kappa_next)
    return sampled_on_road_at(value, state, ahead, u_d, p, u_max, held, dt, with_rate, shortcut)


def sampled_on_road_at(
    value: BarrierValue,
    state: Components,
    ahead: tuple[Scalar, Scalar, Scalar, Scalar],
    u_d: Scalar,
    p: Params,
    u_max: float,
    held: Hold,
    dt: float,
    with_rate: bool,
    shortcut: bool,
) -> tuple[Scalar, FilterOutput]:
    """`sampled_on_road` given the road ahead of the car: the curvature here, the hold's
    offset `(dy, dpsi)` of `road.hold_offset_of` and the curvature at the hold's end (the
    last three read only `with_rate`)."""
    y, psi, e = state
    kappa, travel = ahead[0], p.V * dt
    if with_rate:
        dy, dpsi, kappa_next = ahead[1], ahead[2], ahead[3]
    else:
        dy, dpsi, kappa_next = -kappa * travel * travel / 2.0, -kappa * travel, kappa
    z = dynamics.advance_linear(held.zoh, state, 0.0)
    z = (z[0] + dy, z[1] + dpsi, z[2] - p.l * kappa_next)
    return sampled_filter_from(value, (y, psi, e - p.l * kappa), z, u_d, p, u_max, held, shortcut)
