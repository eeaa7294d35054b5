"""The compiled loop of the fused evaluation (`agents.evaluation.fused`), built once per
controller law, filter, update rule, road knowledge and plant from the rules of
`agents.evaluation.fused_rules` and `agents.evaluation.fused_plant`.

A block is ``(rows, BLOCK)``: the state ``(y_R, psi, e)``, the 11 statistics of
`EpisodeStats`, the position ``s``, then the rows of the plant (`fused_plant.Layout`). Within
a block, time is the outer loop and the episodes the inner one, with no branch on the episode,
so that LLVM runs it in SIMD lanes; the exact corner test runs outside it, where h < 0.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from agents.evaluation import fused_plant, source_cache, statistics
from agents.evaluation import fused_rules as rules
from agents.evaluation.fused_plant import PlantSpec, plant_rules
from agents.evaluation.statistics import EpisodeStats
from lanekeep_env import compiled
from lanekeep_env.compiled import MOTION_SCALARS, every_instant, records
from lanekeep_env.core import ops
from lanekeep_env.model import barriers, safety

if compiled.numba is not None:
    for _fn in (statistics.accumulate, statistics.steering_angle):
        compiled.numba.extending.register_jitable(error_model="numpy")(_fn)

BLOCK = 256
"""Episodes per block: the columns of 256 episodes (14 rows of 8 bytes) fit a core's L1 cache;
512 ran at 0.6 times the speed, 64 to 320 within noise of 256 (single thread, this machine)."""
STAT_DTYPES = (bool, bool, np.int64, np.int64, *[np.float64] * 7)
"""The dtype of each column of `EpisodeStats`; ``load`` and ``store``
in `_kernel` name its 11 rows too, so a new statistic adds a row there."""
POSITION = 14
"""The row of a block that holds the arc length ``s``, after the state and the statistics."""
if len(STAT_DTYPES) != len(EpisodeStats._fields):
    raise RuntimeError(
        "agents.evaluation.fused lays out a row per EpisodeStats field: add the new one"
    )


@lru_cache(maxsize=32)
def kernel(
    command: Any,
    ahead: Any,
    barrier: str | None,
    sampled: bool,
    feedforward: str | None,
    plant: PlantSpec | None = None,
    quadratic: bool = False,
    instants: bool = False,
) -> Any:
    """The compiled loop for one controller law (and its road feedforward ``ahead``, or None),
    filter (``quadratic``: designed on the tyre model, reading the chassis too; ``instants``:
    the every-instant filter), update rule,
    road knowledge (``feedforward=None``: a straight road) and plant (None: model (3) alone),
    once per process."""
    numba = compiled.require_numba()
    params_record, zoh_record = records.params_record, records.zoh_record
    filter_record = (
        rules.quadratic_record(5)
        if quadratic
        else every_instant.design_record
        if instants
        else params_record
    )
    on_road = feedforward is not None
    decide = rules.decide_rule(barrier, sampled, feedforward, quadratic, instants)
    chassis_row = fused_plant.layout_of(plant).chassis
    command_at = rules.command_rule(command, ahead, feedforward is not None)
    advance, margin = rules.motion_rules(feedforward is not None)
    motion_of, state_of, keep_chassis, feed, sensed, moved = plant_rules(plant, advance)
    feed_road, road_of = rules.road_rules(on_road)
    filter_reads_sensors = plant is not None and plant.noisy and not plant.true_state
    # On a curved road too the filter, the car and the scoring run in loops of their own (in
    # one, LLVM did not vectorise it); its scratch rows follow the road's (`fused.run`).
    split = fused_plant.split(plant) or on_road
    scratch = rules.ROAD_ROW + 5 if on_road else fused_plant.layout_of(plant).control

    @numba.njit(inline="always")
    def with_chassis(x: Any, j: int, read: Any) -> Any:  # the tyre filter's (y, psi, e, v, r)
        return (read[0], read[1], read[2], x[chassis_row, j], x[chassis_row + 1, j])

    filter_input = with_chassis if quadratic else numba.njit(inline="always")(lambda x, j, r: r)

    @numba.njit(inline="always")
    def control(
        x: Any,
        j: int,
        s: Any,
        k: int,
        gains: Any,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
    ) -> Any:  # the command as the controller sends it and the filter corrects it
        seen, road_here = sensed(x, j, s), road_of(x, j)
        u_d = command_at(gains, k, seen, road_here)
        read = filter_input(x, j, seen if filter_reads_sensors else s)
        return decide(read, u_d, pf, u_max, held, dt, road_here)

    @numba.njit(inline="always")
    def control_of(
        x: Any,
        j: int,
        s: Any,
        k: int,
        gains: Any,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
    ) -> Any:
        if split:  # left by the filter's loop
            return x[scratch, j], x[scratch + 1, j] != 0.0, x[scratch + 2, j] != 0.0
        return control(x, j, s, k, gains, pf, u_max, held, dt)

    @numba.njit(inline="always")
    def moved_of(
        x: Any,
        j: int,
        m: Any,
        fm: Any,
        z: Any,
        u: float,
        amplitude: float,
    ) -> Any:
        if split:  # moved by the car's loop
            return z
        return moved(m, fm, z, u, x, j, amplitude, road_of(x, j))

    @numba.njit(inline="always")
    def split_loops(
        x: Any,
        k: int,
        m: Any,
        fm: Any,
        amplitude: float,
        gains: Any,
        pf: Any,
        u_max: float,
        held: Any,
        dt: float,
    ) -> None:
        """A split car's filter, then the car, each in a vector loop of its own."""
        if not split:
            return
        for j in range(x.shape[1]):
            s = (x[0, j], x[1, j], x[2, j])
            u, active, singular = control(x, j, s, k, gains, pf, u_max, held, dt)
            x[scratch, j] = u
            x[scratch + 1, j] = 1.0 if active else 0.0
            x[scratch + 2, j] = 1.0 if singular else 0.0
        for j in range(x.shape[1]):
            z = state_of(x, j)
            z_next = moved(m, fm, z, x[scratch, j], x, j, amplitude, road_of(x, j))
            z_next = z_next if x[3, j] == 0.0 else z  # an episode that has ended stays
            x[0, j], x[1, j], x[2, j] = z_next[0], z_next[1], z_next[2]
            keep_chassis(x, j, z_next)

    @numba.njit(inline="always")
    def load(x: Any, j: int) -> Any:  # column j of a block: the state and the statistics
        return (x[0, j], x[1, j], x[2, j]), EpisodeStats(
            x[3, j] != 0.0,
            x[4, j] != 0.0,
            x[5, j],
            x[6, j],
            x[7, j],
            x[8, j],
            x[9, j],
            x[10, j],
            x[11, j],
            x[12, j],
            x[13, j],
        )

    @numba.njit(inline="always")
    def store(x: Any, j: int, s: Any, st: Any) -> None:
        x[0, j], x[1, j], x[2, j] = s
        (
            x[3, j],
            x[4, j],
            x[5, j],
            x[6, j],
            x[7, j],
            x[8, j],
            x[9, j],
            x[10, j],
            x[11, j],
            x[12, j],
            x[13, j],
        ) = st

    @numba.njit(error_model="numpy")
    def block(  # numba types the arguments
        x: Any,
        pc: Any,
        pn: Any,
        pf: Any,
        m: Any,
        held: Any,
        gains: Any,
        u_max: float,
        dt: float,
        steps: int,
        grid: Any,
        tables: Any,
        first: int,
        coefficients: Any,
        scalars: Any,
        gusts: Any,
        every: int,
        noise: Any,
    ) -> None:
        # The plant's arrays come as arguments: an array taken out of a tuple is a local that
        # the loop reference-counts, and that stopped LLVM vectorising it (3x slower).
        travel, last = pc.V * dt, tables.shape[0] - 1
        fm = motion_of(coefficients, scalars)  # numbers and tuples of numbers only
        amplitude = scalars[MOTION_SCALARS]  # read here: a load in the loop stopped it vectorising
        for k in range(steps):
            feed(x, k, first, gusts, noise, every)
            feed_road(x, first, last, grid, tables, travel)
            split_loops(x, k, m, fm, amplitude, gains, pf, u_max, held, dt)
            running, doubtful = 0, 0
            for j in range(x.shape[1]):  # the vector loop: no branch on a straight road
                at = x[POSITION, j]  # the episode's place on its road
                s, st = load(x, j)
                z = state_of(x, j)
                alive = not st.violated
                running += alive
                u, active, singular = control_of(x, j, s, k, gains, pf, u_max, held, dt)
                z_next = moved_of(x, j, m, fm, z, u, amplitude)
                after = (z_next[0], z_next[1], z_next[2])
                keep_chassis(x, j, z_next if alive else z)
                h = barriers.lane_cbf(after, pn)
                error = ops.absolute(after[0])  # the center task's reference is y = 0
                st = statistics.accumulate(
                    st, alive, False, singular, active, (h, after[0], after[2], error), dt
                )
                store(x, j, after if alive else s, st)
                if on_road:
                    x[POSITION, j] = at + travel if alive else at
                doubtful += alive and bool(ops.short_of(h, 0.0))
            if running == 0:
                return  # every episode of the block had ended before this step
            if doubtful:  # the exact corner test, only where h < 0 asks for it
                for j in range(x.shape[1]):
                    s = (x[0, j], x[1, j], x[2, j])
                    if x[3, j] == 0.0 and ops.short_of(barriers.lane_cbf(s, pn), 0.0):
                        e = min(first + j, last)
                        out = ops.short_of(margin(s, x[POSITION, j], pc, grid, tables, e), 0.0)
                        x[3, j] = 1.0 if out else 0.0  # the violation ends its episode here

    @numba.njit(parallel=True, error_model="numpy")
    def run(
        blocks: Any,
        car: Any,
        narrowed: Any,
        flt: Any,
        zoh_car: Any,
        zoh_flt: Any,
        curvature: float,
        decay: float,
        gains: Any,
        u_max: float,
        dt: float,
        steps: int,
        grid: Any,
        tables: Any,
        coefficients: Any,
        scalars: Any,
        gusts: Any,
        every: int,
        noise: Any,
    ) -> None:
        for b in numba.prange(blocks.shape[0]):
            # Built inside the loop: numba cannot hand a named tuple into a parallel region.
            pc, pn, pf = params_record(car), params_record(narrowed), filter_record(flt)
            m, held = zoh_record(zoh_car), safety.Hold(zoh_record(zoh_flt), curvature, decay)
            block(
                blocks[b],
                pc,
                pn,
                pf,
                m,
                held,
                gains,
                u_max,
                dt,
                steps,
                grid,
                tables,
                b * BLOCK,
                coefficients,
                scalars,
                gusts,
                every,
                noise,
            )

    variant = (command, ahead, barrier, sampled, feedforward, plant, quadratic, instants)
    return source_cache.cached(run, variant)
