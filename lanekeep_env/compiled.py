"""The pure functions of `lanekeep_env`, compiled by numba as they are (the ``fast`` extra).

Nothing here restates the math. `numba.extending.register_jitable` registers each pure
function for use in compiled code, and the float branch of every helper of
`lanekeep_env.core.ops` gets a compiled twin; compiled code then calls the very functions the
numpy paths call. `batch_filter` is the filter of a vector wrapper as a loop over the cars;
``agents.evaluation.fused`` builds the fused evaluation on the same registrations. Without numba,
``numba`` is None and callers keep to numpy (`require_numba` says which extra to install).

Threads: a parallel kernel runs on `kernel_threads` threads, the cores that no other
process is running on right now (at least one), so that it does not oversubscribe a shared
machine. ``LANEKEEP_NUM_THREADS=k`` fixes the count; numba's ``NUMBA_NUM_THREADS`` caps it.
"""

from __future__ import annotations

import itertools
import math
import os
import secrets
import time
from collections.abc import Callable
from dataclasses import fields
from functools import cache, lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road
from lanekeep_env.core import linalg, ops
from lanekeep_env.core.params import Params, ParamsRecord
from lanekeep_env.model import (
    barriers,
    corner_test,
    curved,
    dynamics,
    lane,
    linear_filter,
    safety,
)
from lanekeep_env.model.design import FilterDesign
from lanekeep_env.plant import motion
from lanekeep_env.road import geometry

try:
    import numba
    from numba.core import bytecode
    from numba.extending import overload, register_jitable
except ImportError:  # the `fast` extra is not installed
    numba = None  # type: ignore[assignment]
else:
    # numba names each compiled function `qualname$N`, N from a counter that starts at 1 in
    # every process. A loop loaded from the disk cache (`agents.evaluation.source_cache`)
    # brings the names of the process that compiled it, so two loops compiled by two processes
    # and loaded into a third could share a name for two different closures
    # (`kernel.<locals>.block$N`), and the second was linked to the first's code: a fused LCCBF
    # cell returned the unfiltered car's statistics. A random 48-bit start keeps every process's
    # names apart.
    bytecode.FunctionIdentity._unique_ids = itertools.count(secrets.randbits(48) << 8)

PARAM_FIELDS = [f.name for f in fields(Params)]
PARALLEL_MIN_ITEMS = 4096
"""Below this many cars, one thread: handing work to more costs more than it saves."""


def require_numba() -> Any:
    """numba, or an ImportError naming the extra that brings it."""
    if numba is None:
        raise ImportError("compiled kernels need numba: pip install 'lanekeep-lag[fast]'")
    return numba


def params_array(p: Params) -> NDArray[np.float64]:
    """``p`` flattened for compiled code, which rebuilds a `ParamsRecord` from it."""
    return np.array(
        [getattr(p, f) for f in PARAM_FIELDS] + [*p.lane_cbf_coefficients, *p.box_extent]
    )


def zoh_array(p: Params, dt: float) -> NDArray[np.float64]:
    """`lanekeep_env.model.dynamics.zoh_coefficients` flattened, for `zoh_record`."""
    return np.array(dynamics.zoh_coefficients(p, dt))


def hold_arrays(design: FilterDesign, dt: float) -> tuple[NDArray[np.float64], float, float]:
    """The sampled filter's `Hold` flattened: (zoh, curvature,
    decay). A continuous design gets the hold of ``dt``, which its kernel does not read."""
    held = safety.hold(design.method.value, design.params, design.hold or dt)
    return np.array(held.zoh), held.curvature, held.decay


_running_cache: list[float] = [-math.inf, 0.0]  # [time of the last look, cores free then]


def free_cores() -> int:
    """Cores of this process's affinity set that no other task is running on (at least 1).

    Reads the kernel's count of running tasks (Linux ``/proc/stat``) less this process's own
    running threads (`_running_here`): numba's OpenMP workers spin for a while after each
    parallel region, and counted as others they had the next kernel of a vector env's step run
    on one thread (the fused evaluation at half its speed beside a curved vector env). Elsewhere
    the 1-minute load average stands in. Looked up at most once a second.
    """
    now = time.monotonic()
    if now - _running_cache[0] < 1.0:
        return int(_running_cache[1])
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    try:
        with open("/proc/stat") as f:
            running = next(int(x.split()[1]) for x in f if x.startswith("procs_running"))
        others = running - _running_here()
    except (OSError, StopIteration, ValueError):
        others = math.floor(os.getloadavg()[0]) if hasattr(os, "getloadavg") else 0
    _running_cache[:] = [now, max(1, min(available, available - others))]
    return int(_running_cache[1])


def _running_here() -> int:
    """This process's threads that are running now (the caller among them), at least 1: the
    ``R`` states of ``/proc/self/task/*/stat``."""
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 1
    running = 0
    for task in tasks:
        try:
            with open(f"/proc/self/task/{task}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]  # after the command's name
        except (OSError, IndexError):  # the thread ended meanwhile
            continue
        running += state == "R"
    return max(running, 1)


def kernel_threads(items: int) -> int:
    """Threads for a parallel kernel over ``items`` cars or episodes (see the module doc)."""
    cap = require_numba().config.NUMBA_NUM_THREADS
    fixed = os.environ.get("LANEKEEP_NUM_THREADS")
    if fixed is not None:
        if not fixed.isdigit() or int(fixed) < 1:
            raise ValueError(f"LANEKEEP_NUM_THREADS={fixed!r}: must be a positive integer")
        return min(int(fixed), cap)
    return 1 if items < PARALLEL_MIN_ITEMS else min(free_cores(), cap)


if numba is not None:
    # The float branch of each helper of lanekeep_env.core.ops, for compiled code.
    overload(ops.unstack)(lambda state: lambda state: state)
    overload(ops.absolute)(lambda x: lambda x: abs(x))
    overload(ops.sin)(lambda x: lambda x: math.sin(x))
    overload(ops.cos)(lambda x: lambda x: math.cos(x))
    overload(ops.sqrt)(lambda x: lambda x: math.sqrt(x))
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

    @numba.njit
    def params_record(a: Any) -> Any:
        """`params_array` back into a `ParamsRecord`, inside compiled code."""
        return ParamsRecord(  # type: ignore[call-arg]
            a[0],
            a[1],
            a[2],
            a[3],
            a[4],
            a[5],
            a[6],
            a[7],
            a[8],
            a[9],
            a[10],
            a[11],
            a[12],
            a[13],
            (a[14], a[15], a[16], a[17]),
            (a[18], a[19], a[20]),
        )

    @numba.njit
    def zoh_record(a: Any) -> Any:
        """`zoh_array` back into `ZohCoefficients`."""
        return dynamics.ZohCoefficients(a[0], a[1], a[2], a[3], a[4], a[5], a[6])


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


MOTION_SCALARS = 8
"""How many numbers `motion_arrays` gives a car beside its matrices (callers append theirs)."""


def motion_arrays(fm: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A shared car's `lanekeep_env.plant.motion.FlatMotion` as two arrays for compiled code:
    its matrices end to end, and its numbers (`motion_from_arrays` rebuilds it)."""
    scalars = [fm.xi, fm.V, fm.rate or 0.0, fm.substeps, fm.h, fm.decay, fm.period_decay, fm.ramp]
    return (
        np.concatenate([fm.Phi, fm.Gamma, fm.hold_state, fm.hold_inputs]),
        np.array(scalars, dtype=np.float64),
    )


@lru_cache(maxsize=8)
def motion_from_arrays(size: int) -> Any:
    """The compiled inverse of `motion_arrays` for a car of ``size`` states: a `FlatMotion`
    whose matrices are tuples of numbers, held in registers through a vector loop (read from
    an array, LLVM must allow for the loop's stores to other arrays)."""
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple  # an intrinsic: typed by numba, not by its Python signature
    body = size - 1
    lengths = (size * size, 2 * size, body * body, 3 * body)
    ends = np.cumsum((0, *lengths)).tolist()
    a, b, c, d, e = ends
    n_phi, n_gamma, n_state, n_inputs = lengths

    @require_numba().njit(inline="always", error_model="numpy")
    def motion_of(coefficients: Any, scalars: Any) -> Any:
        return motion.FlatMotion(
            tupled(coefficients[a:b], n_phi),
            tupled(coefficients[b:c], n_gamma),
            tupled(coefficients[c:d], n_state),
            tupled(coefficients[d:e], n_inputs),
            scalars[0],
            scalars[1],
            scalars[2],
            False,
            int(scalars[3]),
            scalars[4],
            scalars[5],
            scalars[6],
            scalars[7],
        )

    return motion_of


def batch_period(z: Any, u: Any, d: Any, m: Any, dt: float, fm: Any = None) -> NDArray[np.float64]:
    """`lanekeep_env.plant.motion.propagate` compiled: car by car through
    `lanekeep_env.plant.motion.one_period`, the same numbers (tested); a motion per car, or the
    kinematic model, stays in numpy."""
    if m.per_car or m.Phi is None:
        return motion.propagate(z, u, d, m, dt, fm)
    fm = motion.flat_motion(m, dt) if fm is None else fm
    out = np.empty(z.shape)
    _period_kernel(z.shape[1], fm.rate is not None)(
        np.ascontiguousarray(z, dtype=np.float64),
        np.ascontiguousarray(u, dtype=np.float64),
        np.ascontiguousarray(d, dtype=np.float64),
        *motion_arrays(fm),
        out,
    )
    return out


@lru_cache(maxsize=8)
def _period_kernel(size: int, rated: bool) -> Any:
    from numba.np.unsafe.ndarray import to_fixed_tuple

    tupled: Any = to_fixed_tuple
    motion_of = motion_from_arrays(size)

    period = period_rule(rated)

    @require_numba().njit(error_model="numpy")
    def periods(z: Any, u: Any, d: Any, coefficients: Any, scalars: Any, out: Any) -> None:
        fm = motion_of(coefficients, scalars)
        for i in range(z.shape[0]):
            after = period(fm, tupled(z[i], size), u[i], d[i])
            for k in range(size):
                out[i, k] = after[k]

    return periods


def single_period(fm: Any) -> Callable[[tuple[float, ...], float, float], tuple[float, ...]]:
    """`lanekeep_env.plant.motion.one_period` of one car of the shared motion ``fm`` (a
    `FlatMotion` of a linear car), compiled: the single env's period in about 1 us instead of
    6 (floats), the same numbers as the vector env's `batch_period` (tested)."""
    coefficients, scalars = motion_arrays(fm)
    kernel = _single_period_kernel(math.isqrt(len(fm.Phi)), fm.rate is not None)
    return lambda z, u, d: kernel(coefficients, scalars, z, u, d)


@lru_cache(maxsize=8)
def _single_period_kernel(size: int, rated: bool) -> Any:
    motion_of, period = motion_from_arrays(size), period_rule(rated)

    @require_numba().njit(error_model="numpy")
    def one(coefficients: Any, scalars: Any, z: Any, u: float, d: float) -> Any:
        return period(motion_of(coefficients, scalars), z, u, d)

    return one


@lru_cache(maxsize=2)
def period_rule(rated: bool) -> Any:
    """One car's period in compiled code: with a rate limit, `motion.one_period` (the substeps
    where the limit binds; the limit's rate is 0.0 there, not None, so the choice is made here),
    else the exact period."""
    if rated:
        return motion.one_period
    jit = require_numba().njit(inline="always", error_model="numpy")
    return jit(lambda fm, z, u, d: motion.exact_period(fm, motion.steered(z, u, fm.xi), u, d))


@lru_cache(maxsize=8)
def vector_period_rule(substeps: int) -> Any:
    """One car's period in a vector loop: with a rate limit (its ``substeps`` a period, 0 for
    none), `motion.either_period`, which has no branch on the car, else the exact period."""
    if not substeps:
        return period_rule(False)
    jit = require_numba().njit(inline="always", error_model="numpy")
    return jit(_either_period_written_out(substeps))


def _either_period_written_out(substeps: int) -> Any:
    """`lanekeep_env.plant.motion.either_period` with its loop over the substeps written out:
    straight-line code that LLVM vectorises across cars (a loop of ten substeps it did not
    unroll, and a loop inside kept the loop over the cars scalar)."""
    steps = "".join("    moved = motion.substep(fm, moved, u, d)\n" for _ in range(substeps))
    source = (
        "def either(fm: Any, z: Any, u: Any, d: Any) -> Any:\n"
        "    z = motion.steered(z, u, fm.xi)\n"
        "    moved = z\n"
        f"{steps}"
        "    exact = motion.exact_period(fm, z, u, d)\n"
        "    return motion.picked(motion.binds(fm, z[2], u), moved, exact)\n"
    )
    namespace: dict[str, Any] = {"motion": motion, "Any": Any}
    exec(source, namespace)  # our own template: names only
    return namespace["either"]


def road_margin(state: Any, s: float, p: Params, rd: road.Road) -> float:
    """`lanekeep_env.model.curved.road_margin` for one car, compiled: a single env's step on a
    curved road spends most of its time there in numpy (the same numbers, to round-off)."""
    y, psi, _ = ops.unstack(state)
    params = p.derived("params array", params_array, p)
    return float(_road_margin_kernel()(y, psi, s, params, rd.s, rd.table))


@lru_cache(maxsize=1)
def _road_margin_kernel() -> Any:
    @require_numba().njit(error_model="numpy")
    def margin(y: float, psi: float, s: float, pa: Any, grid: Any, table: Any) -> float:
        return corner_test.road_margin_of((y, psi, 0.0), s, params_record(pa), grid, table)

    return margin


def batch_road_margin(states: Any, s: Any, p: Params, rd: road.Road) -> NDArray[np.float64]:
    """`lanekeep_env.model.curved.road_margin` for a batch, compiled and car by car on the
    threads `kernel_threads` allows; each car on its own row of a batch road."""
    y, psi = (np.asarray(c, dtype=np.float64) for c in ops.unstack(states)[:2])
    out = np.empty(len(y))
    numba.set_num_threads(kernel_threads(len(y)))
    tables = _tables(rd)
    _batch_margin_kernel()(
        np.ascontiguousarray(y),
        np.ascontiguousarray(psi),
        np.ascontiguousarray(s, dtype=np.float64),
        p.derived("params array", params_array, p),
        rd.s,
        tables,
        out,
    )
    return out


@lru_cache(maxsize=1)
def _batch_margin_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def margins(y: Any, psi: Any, s: Any, pa: Any, grid: Any, tables: Any, out: Any) -> None:
        n, last = len(y), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            p = params_record(pa)  # built inside: no named tuple crosses into a parallel region
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                table = tables[min(i, last)]
                out[i] = corner_test.road_margin_of((y[i], psi[i], 0.0), s[i], p, grid, table)

    return margins


def batch_hold_offset(rd: road.Road, s: Any, ds: float) -> tuple[NDArray[np.float64], ...]:
    """`lanekeep_env.road.hold_offset` for a batch, compiled car by car on the threads
    `kernel_threads` allows, each car on its own row of a batch road: bit for bit numpy's
    (tested; it is arithmetic alone), in a tenth of numpy's time for 10,000 cars."""
    s = np.ascontiguousarray(s, dtype=np.float64)
    dy, dpsi = np.empty(len(s)), np.empty(len(s))
    numba.set_num_threads(kernel_threads(len(s)))
    _batch_offset_kernel()(rd.s, _tables(rd), s, float(ds), dy, dpsi)
    return dy, dpsi


def batch_curvature(rd: road.Road, s: Any) -> NDArray[np.float64]:
    """`lanekeep_env.road.curvature` for a batch, compiled as `batch_hold_offset` is."""
    s = np.ascontiguousarray(s, dtype=np.float64)
    out = np.empty(len(s))
    numba.set_num_threads(kernel_threads(len(s)))
    _batch_curvature_kernel()(rd.s, _tables(rd), s, out)
    return out


def _tables(rd: road.Road) -> NDArray[np.float64]:
    """A road's tables as ``(rows, 4, n)``: one row for a single road, one a car for a batch."""
    return np.ascontiguousarray(rd.table.reshape(-1, 4, len(rd.s)))


@lru_cache(maxsize=1)
def _batch_offset_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def offsets(grid: Any, tables: Any, s: Any, ds: float, dy: Any, dpsi: Any) -> None:
        n, last = len(s), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                dy[i], dpsi[i] = road.hold_offset_of(grid, tables[min(i, last)], s[i], ds)

    return offsets


@lru_cache(maxsize=1)
def _batch_curvature_kernel() -> Any:
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def curvatures(grid: Any, tables: Any, s: Any, out: Any) -> None:
        n, last = len(s), tables.shape[0] - 1
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                out[i] = road.curvature_of(grid, tables[min(i, last)], s[i])

    return curvatures


CARS_PER_TASK = 1024
"""Cars a thread takes at a time in `batch_filter` and the batch road kernels."""


@lru_cache(maxsize=16)
def _batch_kernel(barrier: str, sampled: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie

    @numba.njit(error_model="numpy")
    def cars(  # numba types the arguments
        lo: int,
        hi: int,
        states: Any,
        u_d: Any,
        p: Any,
        u_max: float,
        held: Any,
        h: Any,
        u: Any,
        active: Any,
        singular: Any,
    ) -> None:
        for i in range(lo, hi):  # no branch on the car: this loop vectorises
            s = (states[i, 0], states[i, 1], states[i, 2])
            if sampled:
                h[i], out = safety.sampled_filter_step(value, s, u_d[i], p, u_max, held, False)
            else:
                b = with_lie(s, p)
                h[i], out = b.h, safety.safety_filter(u_d[i], b, p.gamma, u_max)
            u[i], active[i], singular[i] = out.u, out.active, out.singular

    @numba.njit(parallel=True, error_model="numpy")
    def run(  # numba types the arguments
        states: Any,
        u_d: Any,
        pa: Any,
        u_max: float,
        zoh: Any,
        curvature: float,
        decay: float,
        h: Any,
        u: Any,
        active: Any,
        singular: Any,
    ) -> None:
        n = states.shape[0]
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            # Built inside the loop: numba cannot hand a named tuple into a parallel region.
            p, held = params_record(pa), safety.Hold(zoh_record(zoh), curvature, decay)
            lo = task * CARS_PER_TASK
            hi = min(n, lo + CARS_PER_TASK)
            cars(lo, hi, states, u_d, p, u_max, held, h, u, active, singular)

    return run


def batch_road_filter(
    design: FilterDesign,
    states: NDArray[np.float64],
    s: NDArray[np.float64],
    rd: road.Road,
    u_d: NDArray[np.float64],
) -> tuple[NDArray[np.float64], safety.FilterOutput]:
    """``design.apply(states, u_d, s, rd)`` for a batch on a curved road, compiled car by car
    (each on its own row of a batch road) on the threads `kernel_threads` allows; the same
    numbers (tested). For a design of model (3) that knows the road (``feedforward`` ``"full"``
    or ``"curvature"``), without ``instants``."""
    n = len(states)
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    dt = design.hold or 1.0  # a continuous design's kernel does not read the hold
    zoh, curvature, decay = hold_arrays(design, dt)
    kernel = _road_filter_kernel(design.barrier, design.sampled, design.feedforward == "full")
    numba.set_num_threads(kernel_threads(n))
    kernel(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(s, dtype=np.float64),
        rd.s,
        _tables(rd),
        np.ascontiguousarray(u_d, dtype=np.float64),
        params_array(design.params),
        design.u_max,
        (zoh, curvature, decay, dt),
        (h, u, active, singular),
    )
    return h, safety.FilterOutput(u, active, singular)


@lru_cache(maxsize=16)
def _road_filter_kernel(barrier: str, sampled: bool, with_rate: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie
    numba = require_numba()

    @numba.njit(parallel=True, error_model="numpy")
    def run(  # numba types the arguments
        states: Any,
        s: Any,
        grid: Any,
        tables: Any,
        u_d: Any,
        pa: Any,
        u_max: float,
        hold: Any,
        out: Any,
    ) -> None:
        n, last = states.shape[0], tables.shape[0] - 1
        (zoh, curvature, decay, dt), (h, u, active, singular) = hold, out
        for task in numba.prange((n + CARS_PER_TASK - 1) // CARS_PER_TASK):
            # Built inside the loop: numba cannot hand a named tuple into a parallel region.
            p, held = params_record(pa), safety.Hold(zoh_record(zoh), curvature, decay)
            for i in range(task * CARS_PER_TASK, min(n, (task + 1) * CARS_PER_TASK)):
                z, table = (states[i, 0], states[i, 1], states[i, 2]), tables[min(i, last)]
                if sampled:
                    h[i], o = safety.sampled_on_road(
                        value, z, s[i], grid, table, u_d[i], p, u_max, held, dt, with_rate, True
                    )
                else:
                    h[i], o = safety.continuous_on_road(
                        with_lie, z, s[i], grid, table, u_d[i], p, u_max, with_rate
                    )
                u[i], active[i], singular[i] = o.u, o.active, o.singular

    return run


def single_filter(
    design: FilterDesign, state: Any, u_d: float
) -> tuple[float, safety.FilterOutput]:
    """``design.apply(state, u_d)`` for one car on a straight road, compiled: the same
    numbers as the Python floats (tested), a few microseconds fewer a step."""
    return single_filter_of(design)(state, u_d)


def single_filter_of(
    design: FilterDesign,
) -> Callable[[Any, float], tuple[float, safety.FilterOutput]]:
    """`single_filter` bound to ``design``, its arrays and compiled kernel looked up once:
    what a filter wrapper calls each step (the lookups cost as much as the kernel)."""
    arrays = _single_arrays(design)
    kernel, u_max = _single_kernel(design.barrier, design.sampled), design.u_max

    def run(state: Any, u_d: float) -> tuple[float, safety.FilterOutput]:
        y, psi, e = state.tolist()
        h, u, active, singular = kernel(y, psi, e, u_d, u_max, *arrays)
        return h, tuple.__new__(safety.FilterOutput, (u, active, singular))

    return run


def _single_arrays(design: FilterDesign) -> tuple[Any, ...]:
    return (params_array(design.params), *hold_arrays(design, 1.0))


@lru_cache(maxsize=16)
def _single_kernel(barrier: str, sampled: bool) -> Any:
    method = barriers.BARRIERS[barrier]
    value, with_lie = method.value, method.with_lie

    @require_numba().njit(error_model="numpy")
    def one(
        y: float,
        psi: float,
        e: float,
        u_d: float,
        u_max: float,
        pa: Any,
        zoh: Any,
        curvature: float,
        decay: float,
    ) -> Any:
        p, s = params_record(pa), (y, psi, e)
        if sampled:
            held = safety.Hold(zoh_record(zoh), curvature, decay)  # one car: the shortcut pays
            h, out = safety.sampled_filter_step(value, s, u_d, p, u_max, held, True)
        else:
            b = with_lie(s, p)
            h, out = b.h, safety.safety_filter(u_d, b, p.gamma, u_max)
        return h, out.u, out.active, out.singular

    return one


def batch_filter(
    design: FilterDesign, states: NDArray[np.float64], u_d: NDArray[np.float64]
) -> tuple[NDArray[np.float64], safety.FilterOutput]:
    """``design.apply(states, u_d)`` for a batch, compiled; the same numbers, faster."""
    n = len(states)
    h, u = np.empty(n), np.empty(n)
    active, singular = np.empty(n, dtype=bool), np.empty(n, dtype=bool)
    zoh, curvature, decay = hold_arrays(design, 1.0)
    kernel = _batch_kernel(design.barrier, design.sampled)
    numba.set_num_threads(kernel_threads(n))
    kernel(
        np.ascontiguousarray(states, dtype=np.float64),
        np.ascontiguousarray(u_d, dtype=np.float64),
        params_array(design.params),
        design.u_max,
        zoh,
        curvature,
        decay,
        h,
        u,
        active,
        singular,
    )
    return h, safety.FilterOutput(u, active, singular)
