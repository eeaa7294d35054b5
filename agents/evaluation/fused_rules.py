"""The rules one step of the fused loop is built from, each in the variant a cell needs.

`agents.evaluation.fused` compiles one loop per controller, filter, update rule and road; each rule
here returns the compiled function for its variant, picked in Python, so that the loop holds
only its own code. A curved road is looked up once a step, out of the vector loop
(`road_rules`), and the variants read what it holds ahead from rows of the block: an array
assigned in the vector loop (even one never read) costs reference counting that stops LLVM
vectorising it (the straight loop ran four times slower).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lanekeep_env import compiled, road
from lanekeep_env.compiled import every_instant
from lanekeep_env.compiled.quadratic import quadratic_array as quadratic_array
from lanekeep_env.compiled.quadratic import quadratic_record as quadratic_record
from lanekeep_env.model import barriers, corner_test, dynamics, lane, linear_filter, safety


def _jit(fn: Any) -> Any:
    return compiled.require_numba().njit(inline="always", error_model="numpy")(fn)


def decide_rule(
    barrier: str | None,
    sampled: bool,
    feedforward: str | None,
    quadratic: bool = False,
    instants: bool = False,
) -> Any:
    """``(u, active, singular)`` of the filter (None: saturation), knowing the road as
    ``feedforward`` says (None or ``"none"``: as if straight) from what it holds ``ahead``
    (`road_rules`). ``quadratic``: a filter designed on the tyre model, a
    `lanekeep_env.model.linear_filter.FlatFilter` (``pf``) on the car's five components.
    ``instants``: the every-instant filter on a straight road, ``pf`` its
    `lanekeep_env.compiled.every_instant.design_record`."""
    if quadratic:
        return _quadratic_rule(sampled)
    value = barriers.BARRIERS[barrier].value if barrier else barriers.lane_cbf
    if instants:
        return _every_instant_rule(value)
    with_lie = barriers.BARRIERS[barrier].with_lie if barrier else barriers.cbf
    full = feedforward == "full"

    def saturate(
        s: Any,
        u_d: float,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
        ahead: Any,
    ) -> Any:
        return min(max(u_d, -u_max), u_max), False, False

    def sampled_here(
        s: Any,
        u_d: float,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
        ahead: Any,
    ) -> Any:
        _, out = safety.sampled_filter_step(value, s, u_d, pf, u_max, held, False)
        return out.u, out.active, out.singular

    def continuous_here(
        s: Any,
        u_d: float,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
        ahead: Any,
    ) -> Any:
        out = safety.safety_filter(u_d, with_lie(s, pf), pf.gamma, u_max)
        return out.u, out.active, out.singular

    def sampled_ahead(
        s: Any,
        u_d: float,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
        ahead: Any,
    ) -> Any:
        _, out = safety.sampled_on_road_at(
            value,
            s,
            (ahead[0], ahead[2], ahead[3], ahead[4]),
            u_d,
            pf,
            u_max,
            held,
            dt,
            full,
            False,
        )
        return out.u, out.active, out.singular

    def continuous_ahead(
        s: Any,
        u_d: float,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
        ahead: Any,
    ) -> Any:
        _, out = safety.continuous_on_road_at(with_lie, s, ahead[0], ahead[1], u_d, pf, u_max, full)
        return out.u, out.active, out.singular

    knows_road = feedforward in ("full", "curvature")
    return _jit(
        saturate
        if barrier is None
        else (sampled_ahead if sampled else continuous_ahead)
        if knows_road
        else sampled_here
        if sampled
        else continuous_here
    )


def _every_instant_rule(value: Any) -> Any:
    def every_instant_here(
        s: Any, u_d: float, pf: Any, u_max: float, held: Any, dt: float, ahead: Any
    ) -> Any:
        p, data = pf
        _, out = every_instant.every_instant_step(value, s, u_d, p, data, u_max, held)
        return out.u, out.active, out.singular

    return _jit(every_instant_here)


def _quadratic_rule(sampled: bool) -> Any:
    def sampled_quadratic(
        z: Any, u_d: float, pf: Any, u_max: float, held: Any, dt: float, ahead: Any
    ) -> Any:
        _, out = linear_filter.sampled_step(pf, z, u_d, False)
        return out.u, out.active, out.singular

    def continuous_quadratic(
        z: Any, u_d: float, pf: Any, u_max: float, held: Any, dt: float, ahead: Any
    ) -> Any:
        _, out = linear_filter.continuous_step(pf, z, u_d)
        return out.u, out.active, out.singular

    return _jit(sampled_quadratic if sampled else continuous_quadratic)


def command_rule(command: Any, ahead: Any, on_road: bool) -> Any:
    """The controller's command as the policy would send it (float32 in and out), plus its
    feedforward ``ahead(gains, kappa, kappa_slope)`` of the observed road where it has one."""
    law = _jit(command)
    steer_ahead = _jit(ahead or _no_feedforward)

    @_jit
    def observed(x: float) -> Any:  # what the policy sees and sends: float32, as the env's spaces
        return np.float64(np.float32(x))

    def command_here(gains: Any, k: int, s: Any, ahead: Any) -> Any:
        return observed(law(gains, k, observed(s[0]), observed(s[1])))

    def command_ahead(gains: Any, k: int, s: Any, ahead: Any) -> Any:
        u = law(gains, k, observed(s[0]), observed(s[1]))
        kappa, slope = observed(ahead[0]), observed(ahead[1])
        return observed(u + steer_ahead(gains, kappa, slope))

    return _jit(command_ahead if on_road and ahead is not None else command_here)


def motion_rules(on_road: bool) -> tuple[Any, Any]:
    """One hold of the linear model (with the road's offset on a curve), and the exact margin
    (the curved lane's on a curve)."""

    def advance_here(m: Any, s: Any, u: float, ahead: Any) -> Any:
        return dynamics.advance_linear(m, s, u)

    def advance_on_road(m: Any, s: Any, u: float, ahead: Any) -> Any:
        after = dynamics.advance_linear(m, s, u)
        return (after[0] + ahead[2], after[1] + ahead[3], after[2])

    def margin_here(s: Any, at: float, pc: Any, grid: Any, tables: Any, e: int) -> Any:
        return lane.lane_margin(s, pc)

    def margin_on_road(s: Any, at: float, pc: Any, grid: Any, tables: Any, e: int) -> Any:
        return corner_test.road_margin_of(s, at, pc, grid, tables[e])

    if on_road:
        return _jit(advance_on_road), _jit(margin_on_road)
    return _jit(advance_here), _jit(margin_here)


def _no_feedforward(gains: Any, kappa: float, kappa_slope: float) -> float:
    return 0.0


ROAD_ROW = 15
"""The first of a curved road's five rows in a block (no plant option runs on a curve): what
the road holds ahead of each episode this step, `road_rules`' ``ahead``."""


def road_rules(on_road: bool) -> tuple[Any, Any]:
    """``feed(x, first, last, grid, tables, travel)``, which writes what the road holds ahead of
    each episode into its rows before a step (the curvature and its slope at ``s``, the hold's
    offset ``(dy, dpsi)`` over ``travel`` and the curvature at ``s + travel``: every road
    lookup of a step, once, out of the vector loop), and ``ahead_of(x, j)``, which reads them.
    On one road for every episode the lookups are made once a block: the episodes still
    running share their position (they start at 0 and move alike), and an ended episode's
    step is not kept."""
    row = ROAD_ROW

    @_jit
    def terms(grid: Any, table: Any, at: float, travel: float) -> Any:
        dy, dpsi = road.hold_offset_of(grid, table, at, travel)
        kappa = road.curvature_of(grid, table, at)
        slope = road.curvature_slope_of(grid, table, at)
        return kappa, slope, dy, dpsi, road.curvature_of(grid, table, at + travel)

    def feed(x: Any, first: int, last: int, grid: Any, tables: Any, travel: float) -> None:
        lead = 0  # the first episode still running (its position is every running one's)
        for j in range(x.shape[1]):
            if x[3, j] == 0.0:
                lead = j
                break
        if last > 0:  # a road per episode
            for j in range(x.shape[1]):
                ahead = terms(grid, tables[min(first + j, last)], x[POSITION_ROW, j], travel)
                for c in range(5):
                    x[row + c, j] = ahead[c]
            return
        shared = terms(grid, tables[0], x[POSITION_ROW, lead], travel)
        for c in range(5):  # a row at a time, the branch out of the loop: it vectorises
            x[row + c, :] = shared[c]

    def nowhere(x: Any, first: int, last: int, grid: Any, tables: Any, travel: float) -> None:
        return None

    if not on_road:
        return _jit(nowhere), _jit(lambda x, j: (0.0, 0.0, 0.0, 0.0, 0.0))
    read = _jit(
        lambda x, j: (x[row, j], x[row + 1, j], x[row + 2, j], x[row + 3, j], x[row + 4, j])
    )
    return _jit(feed), read


POSITION_ROW = 14
"""The row of a block that holds the arc length ``s`` (`agents.evaluation.fused_kernel`)."""
