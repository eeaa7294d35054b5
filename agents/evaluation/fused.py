"""The fused evaluation path: every episode of a cell in one numba-compiled loop.

Nothing here restates the model, a filter, a controller or a statistic: the loop calls the pure
functions that the numpy path calls (registered with numba by `lanekeep_env.compiled`),
the controller's own ``command`` and `agents.evaluation.statistics.accumulate`.

The episodes are laid out as columns, one array per state component and per statistic, and cut
into blocks of `BLOCK` episodes that the threads share out. Within a block, time is the
outer loop and the episodes the inner one, and the inner loop has no branch (the controller,
the filter and the statistics are written with selects), so that it runs in SIMD lanes across
episodes. An episode that has left the lane keeps its state and statistics; the exact corner
test, which needs a sine, runs outside the vector loop, only where the lane CBF is negative
(h >= 0 keeps every corner in the lane).

It runs the controllers that have a pure ``command`` (``linear``, ``limit``, ``bangbang``) on the
``center`` task: on model (3) on straight and curved roads (a road is its breakpoints and one
table per episode, or one for all; the position ``s`` is one more row of a block), and on every
linear car of the plant options on the straight road (`agents.evaluation.fused_plant`);
`agents.evaluation.evaluate` takes the numpy path for everything else. The loop itself is
`agents.evaluation.fused_kernel`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.evaluation import fused_plant, statistics
from agents.evaluation.fused_kernel import BLOCK, POSITION, STAT_DTYPES, kernel
from agents.evaluation.fused_plant import NO_PLANT, Sensed, plant_arrays, spec_of
from agents.evaluation.fused_rules import quadratic_array
from agents.evaluation.statistics import EpisodeStats
from lanekeep_env import compiled
from lanekeep_env.compiled import every_instant
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers
from lanekeep_env.model.design import FilterDesign
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import straight


def supports(policy: Any, task: str) -> bool:
    """Whether the fused path can run this controller on this task (and its car, where
    `agents.evaluation.fused_plant.fusable` says so)."""
    return (
        compiled.numba is not None
        and task == "center"
        and callable(getattr(policy, "command", None))
        and hasattr(policy, "gains")
    )


def run(
    policy: Any,
    design: FilterDesign | None,
    car: Params,
    dt: float,
    u_max: float,
    states: NDArray[np.float64],
    steps: int,
    roads: tuple[Road, Params] | None = None,
    plant: Sensed | None = None,
) -> EpisodeStats:
    """The statistics of episodes from ``states`` of ``policy`` under ``design`` (None: no
    filter) on the linear model with parameters ``car``, for at most ``steps`` periods of
    ``dt``. ``u_max`` is the car's steering limit. ``roads`` is ``(road, narrowed)`` on a curved
    road: one road for every episode, or a batch with a row per episode, and the lane narrowed
    for it (the one the lane CBF h is measured in). ``plant`` is the car's plant options, the
    seed of the first episode's generator and whether the filter reads the true state (see
    `agents.evaluation.fused_plant`); None: model (3) alone."""
    compiled.require_numba()
    if not supports(policy, "center"):
        raise ValueError(f"the fused path needs a controller with a pure command, got {policy}")
    states = np.asarray(states, dtype=np.float64)
    rd, narrowed = roads if roads is not None else (straight(), car)
    spec = None if plant is None else spec_of(plant.plant, plant.true_state, dt)
    arrays, chassis = NO_PLANT, np.zeros((0, len(states)))
    if plant is not None and spec is not None:
        padded = -(-len(states) // BLOCK) * BLOCK
        arrays, chassis = plant_arrays(plant.plant, car, dt, states, steps, plant.seed, padded)
    first = statistics.start(barriers.lane_cbf(states, narrowed), states[:, 2], states[:, 0])
    layout = fused_plant.layout_of(spec)
    if roads is not None and spec is not None:
        raise ValueError("the plant options run on the straight road only")
    road_rows = 8 if roads is not None else 0  # the road ahead (5, at ROAD_ROW), scratch (3)
    rows = np.zeros((layout.rows + road_rows, len(states)))
    rows[:3], rows[3:POSITION] = states.T, np.array([*first], dtype=np.float64)
    if layout.chassis >= 0:
        rows[layout.chassis : layout.chassis + 2] = chassis
    blocks = _to_blocks(rows)
    quadratic = design is not None and design.linear is not None  # designed on the tyre model
    if quadratic and layout.chassis < 0:
        raise ValueError("a filter designed on the tyre model needs the dynamic car (its chassis)")
    instants = design is not None and design.instants is not None
    if instants and roads is not None:
        raise ValueError("the every-instant filter runs fused on the straight road only")
    if design is not None and design.linear is not None:
        flt = quadratic_array(design.linear.flat)
    elif design is not None and instants:
        flt = every_instant.design_array(design)
    else:
        flt = compiled.params_array(design.params if design else car)
    zoh_flt, curvature, decay = (
        compiled.hold_arrays(design, dt)
        if design and not quadratic
        else (compiled.zoh_array(car, dt), 0.0, 0.0)
    )
    feedforward = None if roads is None else design.feedforward if design else "none"
    ahead = type(policy).feedforward if getattr(policy, "observes_road", False) else None
    compiled_loop = kernel(
        type(policy).command,
        ahead,
        design.barrier if design else None,
        bool(design and design.sampled),
        feedforward,
        spec,
        quadratic,
        instants,
    )
    compiled.numba.set_num_threads(compiled.kernel_threads(len(states)))
    compiled_loop(
        blocks,
        compiled.params_array(car),
        compiled.params_array(narrowed),
        flt,
        compiled.zoh_array(car, dt),
        zoh_flt,
        curvature,
        decay,
        np.array(policy.gains, dtype=np.float64),
        u_max,
        dt,
        steps,
        rd.s,
        np.ascontiguousarray(rd.table.reshape(-1, 4, len(rd.s))),
        *arrays,
    )
    stats = _from_blocks(blocks, len(states))[3:POSITION]
    return EpisodeStats(*(row.astype(t) for row, t in zip(stats, STAT_DTYPES, strict=True)))


def _to_blocks(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(R, N)`` rows as ``(blocks, R, BLOCK)``, each block contiguous; the last one padded
    with copies of the last episode, whose results are dropped."""
    n = rows.shape[1]
    count = -(-n // BLOCK)
    padded = np.concatenate([rows, np.repeat(rows[:, -1:], count * BLOCK - n, axis=1)], axis=1)
    return np.ascontiguousarray(padded.reshape(len(rows), count, BLOCK).transpose(1, 0, 2))


def _from_blocks(blocks: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    return blocks.transpose(1, 0, 2).reshape(blocks.shape[1], -1)[:, :n]
