"""The sampled filter that keeps its barrier, and the lane's, >= 0 at every instant of the hold.

The sampled filter of `lanekeep_env.model.safety` enforces its condition at the end of the hold
only, so between updates its barrier can dip (measured, docs/filters.md). This one enforces it at
`count` instants `tau_j = j dt / count` inside the hold, on two barriers: the filter's own `B`
and the lane CBF `h` (13), which is what keeps the box in the lane. On model (3) under a
zero-order hold, `x(tau) = Phi(tau) x_k + Gamma(tau) u`, so each barrier at each instant is a
quadratic in the held `u` (concave: its `u^2` coefficient `Gamma' Q Gamma` is negative for
every barrier here), and each condition keeps an interval of commands; their
intersection is an interval too, and `u_d` is clipped into it.

**What lies between the instants** is bounded, not sampled. A barrier is a quadratic
`B(x) = x'Qx + q'x + d`, so along the hold `B'' = 2 x_dot' Q x_dot + (2Qx + q)' x_ddot`, and
`|B''| <= M` follows from bounds on `|x|`, `|x_dot|`, `|x_ddot|` over the hold
(`lanekeep_env.model.hold_bounds`). A function whose second derivative is at most `M` in size
lies at most `M delta^2 / 8` below the chord between two points `delta` apart. The filter
therefore asks each barrier to stay above `eps = M delta^2 / 8` at the instants:

* the filter's own barrier: `B(x(tau_j)) >= eps_B + exp(-gamma tau_j) (B(x_k) - eps_B)`, the
  discrete CBF condition on `B - eps_B` (at `count = 1`, `eps = 0` the sampled filter's);
* the lane's: `h(x(tau_j)) >= eps_h`.

**A disturbance of known bound** (`Gust`: `|d| <= D` on the lateral velocity or the yaw rate,
held over each hold, as the env's gusts are) moves `x(tau)` by `d` times a known response, so
each barrier at each instant is concave in `d` too, and its least value over `[-D, D]` lies at
`d = D` or `d = -D`: the filter asks every condition at both, exactly, and bounds `B''` with
`d` in it.

**On a curved road** the hold is predicted on the small-angle model of the road, `x(tau) =
Phi(tau) x_k + Gamma(tau) u + w(tau)` with the road's known offset `w`
(`lanekeep_env.road.hold_offset_of`), and the filter's own barrier is read at the steering
beyond the previewed curvature, `e - l kappa_P` (`preview`); each condition is the same
concave quadratic in `u`, shifted, and the margins bound `B''` with the road's curvature and
its rates in it.

**Proven** (docs/guarantees.md): on the filter's model (3) on a straight road, under any
disturbance within the `Gust` held over each hold, from a state with `B >= eps_B`, `h >= eps_h`
and `|e| <= u_max`, while the filter is feasible at every update, `B >= 0` and `h >= 0` at
every instant of every hold, and both stay above their `eps` at the updates; and on the
small-angle model of a curved road with a preview, the same of the previewed barrier `B_P`
and `h` for the car without disturbances (with the gust, rate or ISSf option beside, which
only add conditions; under gusts there, argued but not tested).
The bounds on `|x|` come from `h >= 0` at the update (which bounds `y_R` and `psi`),
`|e| <= u_max` (the lag keeps `e` between its start and `u`), the disturbance's bound and the
hold's length. Nothing
proves that the filter stays feasible: where no admissible command meets every condition it
sends what the one-step sampled filter sends and reports `singular`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road
from lanekeep_env.core import ops
from lanekeep_env.core.ops import Components, Scalar, State, unstack
from lanekeep_env.core.params import Params
from lanekeep_env.model import dynamics, gusts, issf, preview, rate_limit, safety
from lanekeep_env.model.barriers import BarrierValue, lane_cbf
from lanekeep_env.model.gusts import NO_GUST, Gust
from lanekeep_env.model.hold_bounds import curvature_bound, quadratic_form, road_margins
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.preview import RoadAhead, RoadBounds
from lanekeep_env.model.rate_invariant import InvariantSet, set_barrier
from lanekeep_env.model.safety import FilterOutput

Array = NDArray[np.float64]
MAX_INSTANTS = 1024
"""The most instants a hold may be checked at: beyond, the margin is already negligible."""


class Instants(NamedTuple):
    """What the every-instant filter needs of one hold, fixed by the barrier, `p`, `dt`,
    `count` and `u_max`: each field an array over the instants, but the margins."""

    zoh: dynamics.ZohCoefficients  # Phi(tau_j), Gamma(tau_j), each entry (count,)
    decay: Array  # exp(-gamma tau_j)
    own_curvature: Array  # the u^2 coefficient of B(x(tau_j))
    lane_curvature: Array  # the u^2 coefficient of h(x(tau_j))
    own_margin: Any  # eps_B = M_B delta^2 / 8: a float, or a column of a row per car on roads
    lane_margin: Any  # eps_h
    gust: Components  # x(tau_j) under a unit disturbance held from the hold's start
    buffer: float  # c_D: how far above 0 the own barrier is kept, for the disturbance


def instants(
    value: BarrierValue, p: Params, dt: float, count: int, u_max: float, gust: Gust = NO_GUST
) -> Instants:
    """The `Instants` of a barrier (memoised on `p`)."""
    key = ("instants", value, dt, count, u_max, gust)
    return p.derived(key, _instants, value, p, dt, count, u_max, gust)


def _instants(
    value: BarrierValue, p: Params, dt: float, count: int, u_max: float, gust: Gust
) -> Instants:
    times = dt * np.arange(1, count + 1) / count
    rows = [dynamics.zoh_coefficients(p, float(t)) for t in times]
    columns = (np.array(column) for column in zip(*rows, strict=True))
    zoh = dynamics.ZohCoefficients(*columns)  # type: ignore[arg-type]  # arrays, elementwise
    gain = (zoh.y_u, zoh.psi_u, zoh.e_u)
    chord = (dt / count) ** 2 / 8.0  # how far below its chord a function of B'' <= 1 can lie
    return Instants(
        zoh,
        np.exp(-p.gamma * times),
        _curvature(value, gain, p),
        _curvature(lane_cbf, gain, p),
        curvature_bound(value, p, dt, u_max, gust) * chord,
        curvature_bound(lane_cbf, p, dt, u_max, gust) * chord,
        gusts.response(p, times, gust.channel),
        gusts.buffer(p, gust) if gust.bound else 0.0,
    )


def _curvature(value: BarrierValue, gain: Components, p: Params) -> Array:
    """`Gamma' Q Gamma`: the `u^2` coefficient of B one instant ahead. From `Q` itself, since
    `(B(Gamma) + B(-Gamma))/2 - B(0)` cancels to noise where `Gamma` is tiny (the first of
    many instants)."""
    g = np.stack(gain)  # (3, count)
    return np.asarray(np.einsum("ik,ij,jk->k", g, quadratic_form(value, p).Q, g))


def admissible(
    value: Callable[..., Any],
    z: Components,
    m: dynamics.ZohCoefficients,
    curvature: Any,
    floor: Any,
    p: Any,
) -> tuple[Any, Any, Any]:
    """`(low, high, feasible)`: the commands with `B(z + Gamma u) >= floor`, at each instant:
    elementwise, on numpy arrays or (compiled, `lanekeep_env.compiled.every_instant`) floats.

    The roots of the concave quadratic by the cancellation-free formula: near the hold's start
    `Gamma` is tiny, its `u^2` coefficient tinier, and one root runs off to infinity, as it
    should, while the other stays exact. `p` is what `value` reads beside the state: the
    barrier's `Params`, or the invariant set's `(X, level)` (`rate_invariant.set_barrier`).
    """
    b_zero = value(z, p)
    slope = value((z[0] + m.y_u, z[1] + m.psi_u, z[2] + m.e_u), p) - b_zero - curvature
    return concave_interval(curvature, slope, b_zero - floor)


def concave_interval(a2: Any, a1: Any, a0: Any) -> tuple[Any, Any, Any]:
    """`(low, high, feasible)`: the `u` with `a2 u^2 + a1 u + a0 >= 0` for `a2 < 0`, by the
    cancellation-free formula (see `admissible`); elementwise, on arrays or floats."""
    radicand = a1 * a1 - 4.0 * a2 * a0
    root = ops.sqrt(ops.maximum(radicand, 0.0))
    far = -0.5 * (a1 + ops.copysign(root, a1))
    first = far / a2
    second = ops.select(far == 0.0, 0.0, a0 / ops.select(far == 0.0, 1.0, far))
    return ops.minimum(first, second), ops.maximum(first, second), radicand >= 0.0


def every_instant_command(
    value: BarrierValue,
    state: State,
    u_d: Scalar,
    p: Params,
    u_max: float,
    dt: float,
    count: int,
    gust: Gust = NO_GUST,
    rate: float | None = None,
    robust: Issf | None = None,
    ahead: RoadAhead | None = None,
    invariant: InvariantSet | None = None,
) -> tuple[Scalar, FilterOutput]:
    """`(B(x_k), filter output)`: `u_d` clipped into the commands that keep `B` and `h` above
    their margins at `count` instants of the hold (see the module), under every disturbance
    within `gust` held over the hold, within `rate`'s box (`rate_limit`), and with the floor
    raised by the input-to-state-safe term `robust` (`issf`). On a curved road, `ahead` is
    the road and its preview (`preview`): the hold is predicted with the road's offset and
    the own barrier read at `e - l kappa_P`. With `invariant` (`rate_invariant`), the
    commands also keep the state in its set one hold ahead, where that leaves a command (in
    the set it always does). One state
    `(3,)` with a float `u_d`, or a batch `(N, 3)` with `(N,)`."""
    components = unstack(state)
    y, psi, e = (np.asarray(x, dtype=np.float64)[..., None] for x in components)
    now: Components = (y, psi, e)  # a column: the instants run along the last axis
    held = instants(value, p, dt, count, u_max, gust)
    free = dynamics.advance_linear(held.zoh, now, 0.0)  # each (N, count): the response at u = 0
    present = None
    if ahead is not None:
        now, free, present, held = _on_road(value, now, free, held, p, dt, u_max, gust, ahead)
    b_now = np.asarray(value(now, p))
    rise = 0.0 if robust is None else _issf_rise(value, now, b_now, held, p, robust)
    low, high, feasible = _commands_kept(value, free, b_now, held, p, gust.bound, rise)
    box_low, box_high = np.full_like(low, -u_max), np.full_like(high, u_max)
    if rate is not None:  # the commands the rate-limited motor follows (`rate_limit`)
        reach_low, reach_high = rate_limit.command_box(e[..., 0], p, rate)
        box_low, box_high = np.maximum(box_low, reach_low), np.minimum(box_high, reach_high)
    low, high = np.maximum(low, box_low), np.minimum(high, box_high)
    feasible &= low <= high
    if invariant is not None:  # kept where it leaves a command: always in the set (its theorem)
        low, high = narrowed(low, high, *_kept_in_set(invariant, now, free, held, p))
    if present is not None:  # kept where it leaves a command, else dropped: not in the theorem
        low, high = _with_present(value, present, held, p, gust.bound, low, high)
    u_saturated = np.clip(u_d, -u_max, u_max)
    u = np.clip(u_saturated, low, np.maximum(low, high))
    if not np.all(feasible):  # the one-step filter's command, only where it is sent
        u = np.where(feasible, u, _one_step(value, components, u_d, p, u_max, dt, ahead))
    out = FilterOutput(u, u != u_saturated, ~feasible)
    h = b_now[..., 0]
    if not ops.is_batch(components[0]):
        return float(h), FilterOutput(float(u), bool(out.active), bool(out.singular))
    return h, out


def _on_road(
    value: BarrierValue,
    now: Components,
    free: Components,
    held: Instants,
    p: Params,
    dt: float,
    u_max: float,
    gust: Gust,
    ahead: RoadAhead,
) -> tuple[Components, Components, Components, Instants]:
    """The state, the free response (and the free response read at the present curvature,
    `e - l kappa`) and the margins on the road `ahead`: `(y_R, psi)` moved by
    the road's offset at each instant (`road.hold_offset_of`, exact on the small-angle
    model), the steering read beyond the previewed curvature (`e - l kappa_P`), and the chord
    margins for the road's sharpest curvature and fastest change of it (`preview.RoadBounds`)."""
    s = np.asarray(ahead.s, dtype=np.float64)[..., None]
    travel = p.V * dt * np.arange(1, len(held.decay) + 1) / len(held.decay)
    dy, dpsi = road.hold_offset_of(ahead.grid, ahead.table, s, travel)  # type: ignore[arg-type]
    reference = preview.previewed_curvature(ahead.grid, ahead.table, s + travel, ahead.distance)
    here = preview.previewed_curvature(ahead.grid, ahead.table, s, ahead.distance)
    present_kappa = road.curvature_of(ahead.grid, ahead.table, s + travel)
    present = (free[0] + dy, free[1] + dpsi, free[2] - p.l * present_kappa)
    free = (free[0] + dy, free[1] + dpsi, free[2] - p.l * reference)
    now = (now[0], now[1], now[2] - p.l * here)
    bounds = RoadBounds(*preview.road_extremes(ahead.table), ahead.distance)
    own, lane_margin = road_margins(value, p, dt, len(held.decay), u_max, gust, bounds)
    if np.ndim(own):  # a row per car, a column as the state's
        own, lane_margin = own[:, None], lane_margin[:, None]
    return now, free, present, held._replace(own_margin=own, lane_margin=lane_margin)


def _kept_in_set(
    invariant: InvariantSet, now: Components, free: Components, held: Instants, p: Params
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """The commands with `h_E(x_{k+1}) >= exp(-gamma dt) h_E(x_k)` (and a hair more,
    `InvariantSet.floor`) for the set's barrier `h_E` (`rate_invariant`), one hold ahead: the
    last instant's condition, as `admissible` finds it for any concave quadratic."""
    columns = [np.asarray(c)[-1:] for c in held.zoh]  # the hold's end: one instant, (1,)
    end = dynamics.ZohCoefficients(*columns)  # type: ignore[arg-type]  # arrays, elementwise
    floor = invariant.floor(now, float(held.decay[-1]))
    y, psi, e = (np.asarray(x)[..., -1:] for x in free)
    form = (invariant.X, invariant.level)
    args = (set_barrier, (y, psi, e), end, set_curvature(invariant, held), floor, form)
    low, high, ok = admissible(*args)
    return low[..., 0], high[..., 0], ok[..., 0]


def set_curvature(invariant: InvariantSet, held: Instants) -> float:
    """`-Gamma(dt)' X Gamma(dt)`: the `u^2` coefficient of the set's barrier one hold ahead."""
    zoh = held.zoh
    gain = np.array([np.asarray(c)[-1] for c in (zoh.y_u, zoh.psi_u, zoh.e_u)])
    return -float(gain @ invariant.X @ gain)


def _one_step(
    value: BarrierValue,
    state: Components,
    u_d: Scalar,
    p: Params,
    u_max: float,
    dt: float,
    ahead: RoadAhead | None,
) -> Scalar:
    """The one-step sampled filter's command, the every-instant filter's fallback; on a road,
    the sampled filter on it with the full feedforward (`safety.sampled_on_road`)."""
    if ahead is None:
        return safety.sampled_filter_command(value, state, u_d, p, u_max, dt)[1].u
    held = safety.hold(value, p, dt)
    args = (u_d, p, u_max, held, dt, True, True)
    return safety.sampled_on_road(value, state, ahead.s, ahead.grid, ahead.table, *args)[1].u


def _issf_rise(
    value: BarrierValue, now: Components, b_now: Array, held: Instants, p: Params, robust: Issf
) -> Array:
    """`(1 - exp(-gamma tau_j)) / gamma * (L_E B)^2 / eps(B)` at each instant: the term
    (ISSf) of `issf`, held over the hold."""
    form = quadratic_form(value, p)
    slope = issf.channel_slope(form.Q, form.q, now, issf.channel_index(robust.channel))
    with np.errstate(divide="ignore", over="ignore"):  # far outside: eps(B) underflows
        rate = issf.term(slope, b_now, robust.epsilon, robust.lam)
    return issf.rise(held.decay, p.gamma, rate)


def _commands_kept(
    value: BarrierValue,
    free: Components,
    b_now: Array,
    held: Instants,
    p: Params,
    bound: float,
    rise: Array | float = 0.0,
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """The interval of commands meeting every condition, at every instant, for both barriers
    and both extremes of the disturbance (each barrier is concave in it, so its minimum over
    the disturbance's interval lies at one end); and whether each condition is feasible.
    `free`: each instant's state at `u = 0`, in the barrier's coordinates."""
    keep = held.own_margin + held.buffer  # the own barrier's floor at the instants
    own_floor = keep + held.decay * (b_now - keep) + rise
    lane_floor = np.full_like(own_floor, 1.0) * held.lane_margin
    conditions = [
        (value, held.own_curvature, own_floor),
        (lane_cbf, held.lane_curvature, lane_floor),
    ]
    return _interval(conditions, free, held, p, bound, b_now.shape[:-1])


def _interval(
    conditions: list[tuple[BarrierValue, Array, Array]],
    free: Components,
    held: Instants,
    p: Params,
    bound: float,
    shape: tuple[int, ...],
) -> tuple[Array, Array, NDArray[np.bool_]]:
    """The commands meeting each `(barrier, u^2 coefficient, floor)` at every instant from the
    free response `free`, at both extremes of the disturbance."""
    low, high = np.full(shape, -np.inf), np.full(shape, np.inf)
    feasible = np.ones(shape, dtype=bool)
    for shift in (bound, -bound) if bound else (0.0,):
        g = held.gust
        z = (free[0] + shift * g[0], free[1] + shift * g[1], free[2] + shift * g[2])
        for barrier, curvature, floor in conditions:
            with np.errstate(divide="ignore", invalid="ignore"):  # a root at infinity is one
                below, above, ok = admissible(barrier, z, held.zoh, curvature, floor, p)
            low = np.maximum(low, np.max(below, axis=-1))
            high = np.minimum(high, np.min(above, axis=-1))
            feasible &= np.all(ok, axis=-1)
    return low, high, feasible


def _with_present(
    value: BarrierValue,
    present: Components,
    held: Instants,
    p: Params,
    bound: float,
    low: Array,
    high: Array,
) -> tuple[Array, Array]:
    """`[low, high]` narrowed by the present curvature's condition (the own barrier at
    `e - l kappa` above its margin at the instants), where that leaves a command; unchanged
    where it does not, or where `[low, high]` is empty already."""
    floor = np.full_like(present[0], 1.0) * (held.own_margin + held.buffer)
    both = [(value, held.own_curvature, floor)]
    return narrowed(low, high, *_interval(both, present, held, p, bound, low.shape))


def narrowed(low: Any, high: Any, extra_low: Any, extra_high: Any, ok: Any) -> tuple[Any, Any]:
    """`[low, high]` cut to `[extra_low, extra_high]` where that condition is feasible
    (``ok``) and leaves a command; unchanged where not, or where `[low, high]` is empty.
    Elementwise, on arrays or floats."""
    narrowed_low, narrowed_high = ops.maximum(low, extra_low), ops.minimum(high, extra_high)
    kept = ok & (narrowed_low <= narrowed_high)
    return ops.select(kept, narrowed_low, low), ops.select(kept, narrowed_high, high)
