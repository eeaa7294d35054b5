"""The pure functions of `lanekeep_env`, registered for compiled code as they are.

Nothing here restates the math. `numba.extending.register_jitable` registers each pure
function for use in compiled code, and the float branch of every helper of
`lanekeep_env.core.ops` gets a compiled twin; compiled code then calls the very functions the
numpy paths call. Importing `lanekeep_env.compiled` registers them.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

from lanekeep_env import road
from lanekeep_env.compiled.threads import numba
from lanekeep_env.core import linalg, ops
from lanekeep_env.model import (
    barriers,
    corner_test,
    curved,
    dynamics,
    lane,
    linear_filter,
    safety,
)
from lanekeep_env.plant import motion
from lanekeep_env.road import geometry

if numba is not None:
    from numba.extending import overload, register_jitable

    # The float branch of each helper of lanekeep_env.core.ops, for compiled code.
    overload(ops.unstack)(lambda state: lambda state: state)
    overload(ops.absolute)(lambda x: lambda x: abs(x))
    overload(ops.sin)(lambda x: lambda x: math.sin(x))
    overload(ops.cos)(lambda x: lambda x: math.cos(x))
    overload(ops.sqrt)(lambda x: lambda x: math.sqrt(x))
    overload(ops.copysign)(lambda x, sign_of: lambda x, sign_of: math.copysign(x, sign_of))
    overload(ops.tan)(lambda x: lambda x: math.tan(x))
    overload(ops.arctan)(lambda x: lambda x: math.atan(x))
    overload(ops.sign)(lambda x: lambda x: 1.0 if x > 0 else -1.0 if x < 0 else 0.0)
    overload(ops.any_true)(lambda x: lambda x: bool(x))
    overload(ops.clip)(lambda x, low, high: lambda x, low, high: min(max(x, low), high))
    overload(ops.select)(lambda c, a, b: lambda c, a, b: a if c else b)
    overload(ops.maximum)(lambda x, y: lambda x, y: max(x, y))
    overload(ops.short_of)(lambda x, limit: lambda x, limit: not x >= limit)
    overload(ops.minimum)(lambda x, y: lambda x, y: min(x, y))

    @overload(road.segment)
    def _segment(grid: Any, table: Any, s: Any) -> Any:
        """The lookup of one road ``(4, n)`` at one ``s``, as a scalar search."""

        def lookup(grid: Any, table: Any, s: Any) -> Any:
            return _segment_at(grid, table, np.searchsorted(grid, s, side="right") - 1, s)

        return lookup

    @register_jitable(inline="always")
    def _segment_at(grid: Any, table: Any, i: int, s: Any) -> Any:
        """`road.segment` of ``s`` in the segment ``i`` found for it (-1: before s = 0)."""
        if i < 0:
            return s, table[0, 0], 0.0, 0.0, 0.0
        return s - grid[i], table[0, i], table[1, i], table[2, i], table[3, i]

    @overload(road.constant_stretch)
    def _constant_stretch(grid: Any, table: Any, s: Any) -> Any:
        """The stretch of one road ``(4, n)`` around one ``s``, as a scalar search."""

        def stretch(grid: Any, table: Any, s: Any) -> Any:
            index = np.searchsorted(grid, s, side="right") - 1
            j = max(index, 0)
            kappa, arc = table[0, j], table[1, j] == 0.0
            if index < 0:
                return kappa, -math.inf, (grid[1] if len(grid) > 1 else math.inf) if arc else 0.0
            if not arc:
                return kappa, math.inf, -math.inf
            high = grid[j + 1] if j + 1 < len(grid) else math.inf
            return kappa, -math.inf if j == 0 else grid[j], high

        return stretch

    @overload(geometry.centre_line)
    def _centre_line(grid: Any, table: Any, s: Any, sigma: Any) -> Any:
        """The centre line of one point: `geometry.centre_line_of`, piece by piece."""

        def one(grid: Any, table: Any, s: Any, sigma: Any) -> Any:
            return geometry.centre_line_of(grid, table, s, sigma)

        return one

    @overload(motion.affine, inline="always")
    def _affine(M: Any, z: Any, B: Any, w: Any) -> Any:
        """``M z + B w`` written out with constant indices, each row's sum left to right as
        `lanekeep_env.plant.motion.row_dot` adds it: straight-line code on the tuples' own
        entries, which LLVM vectorises across cars (a loop over a tuple, or an index it must
        compute, it did not: the dynamic car ran five times slower)."""
        return _affine_written_out(len(z), len(w))

    @overload(motion.picked, inline="always")
    def _picked(flag: Any, a: Any, b: Any) -> Any:
        """``motion.picked`` written out with constant indices (see ``_affine``)."""
        return _picked_written_out(len(a))

    @overload(linalg.dot, inline="always")
    def _dot(a: Any, b: Any) -> Any:
        """``a . b`` written out with constant indices, left to right as
        `lanekeep_env.core.linalg.row_dot` adds it (see ``_affine``)."""
        return _dot_written_out(len(a))

    for _fn in (
        motion.substepped,
        motion.one_period,
        barriers._lane_value,
        barriers._lane_terms,
        barriers._backstepping_gap,
        barriers.lane_cbf,
        barriers.predicted_state,
        barriers.cbf,
        barriers.lccbf,
        barriers.lccbf_value,
        barriers.bscbf,
        barriers.hocbf,
        dynamics.advance_linear,
        lane.lane_margin,
        safety.safety_filter,
        safety.nearest_feasible,
        safety._held,
        safety._quadratic_at,
        safety.continuous_on_road,
        safety.sampled_on_road,
        road.curvature_of,
        road.curvature_slope_of,
        road.heading_of,
        road.heading_integral_of,
        road.heading_on,
        road.heading_integral_on,
        road.hold_offset_of,
        curved.corners,
        curved.corner_point,
        curved.foot_point,
        curved._from_centre,
        geometry.clothoid_piece,
        geometry.centre_line_of,
        geometry._piece_curvature,
        geometry._chained,
        curved.arc_offset,
        curved.on_the_arc,
        corner_test.road_margin_of,
        corner_test.corner_bound,
        corner_test._slope_near,
        road.slope_within,
    ):
        register_jitable(error_model="numpy")(_fn)  # no Python zero-division checks
    # Called from the vector loop of a kernel: inlined in numba's IR, so that LLVM sees one loop
    # body it can vectorise (a call left to LLVM's inliner cost the fused path three quarters;
    # the sampled filter step and the BSCBF and HOCBF values left to it, which it did not
    # inline into a loop body that large, ran those filters' loops 10x slower than LCCBF's).
    # Not inlined: functions called with *args (numba's IR inlining takes no such call).
    for _inlined in (
        motion.steered,
        motion.exact_period,
        motion.binds,
        motion.substep,
        motion._steering_after,
        motion._bent,
        linear_filter.barrier_value,
        linear_filter.lie_derivatives_of,
        linear_filter.sampled_condition,
        linear_filter.sampled_step,
        linear_filter.continuous_step,
        barriers.bscbf_value,
        barriers.hocbf_value,
        safety.sampled_filter_step,
        safety.sampled_filter_from,
        safety.sampled_on_road_at,
        safety.continuous_on_road_at,
    ):
        register_jitable(error_model="numpy", inline="always")(_inlined)


@cache
def _affine_written_out(n: int, inputs: int) -> Any:
    """`lanekeep_env.plant.motion.affine` for ``n`` states and ``inputs`` inputs as source
    with constant indices (the same sums in the same order), compiled into the caller."""

    def dot(matrix: str, vector: str, i: int, size: int) -> str:
        return " + ".join(f"{matrix}[{i * size + k}] * {vector}[{k}]" for k in range(size))

    rows = [f"{dot('M', 'z', i, n)} + ({dot('B', 'w', i, inputs)})" for i in range(n)]
    # Annotated as the overload is (exec keeps this module's postponed annotations): numba
    # compares the two signatures.
    arguments = ", ".join(f"{name}: Any" for name in "MzBw")
    source = f"def affine({arguments}) -> Any:\n    return ({', '.join(rows)},)\n"
    namespace: dict[str, Any] = {}
    exec(source, namespace)  # our own template: numbers and names only
    return namespace["affine"]


@cache
def _picked_written_out(n: int) -> Any:
    """`lanekeep_env.plant.motion.picked` of two ``n``-tuples as source with constant indices."""
    items = ", ".join(f"a[{k}] if flag else b[{k}]" for k in range(n))
    namespace: dict[str, Any] = {}
    source = f"def picked(flag: Any, a: Any, b: Any) -> Any:\n    return ({items},)\n"
    exec(source, namespace)  # our own template: numbers and names only
    return namespace["picked"]


@cache
def _dot_written_out(n: int) -> Any:
    """`lanekeep_env.core.linalg.dot` of two ``n``-tuples as source with constant indices."""
    total = " + ".join(f"a[{k}] * b[{k}]" for k in range(n))
    namespace: dict[str, Any] = {}
    exec(f"def dot(a: Any, b: Any) -> Any:\n    return {total}\n", namespace)  # our template
    return namespace["dot"]
