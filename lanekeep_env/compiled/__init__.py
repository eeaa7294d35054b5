"""The pure functions of `lanekeep_env`, compiled by numba as they are (the ``fast`` extra).

Nothing here restates the math: `twins` registers the very functions the numpy paths call,
and the kernels call them car by car. By concern:

- `threads`: numba itself (None without the extra; `require_numba` names the extra) and the
  threads a parallel kernel runs on (`kernel_threads`: the cores no other process is running
  on, so that a shared machine is not oversubscribed);
- `twins`: the registrations, and the compiled twin of each helper of `lanekeep_env.core.ops`;
- `records`: the numpy side's values as arrays of numbers, and their compiled inverses;
- `periods`: a car's period (`lanekeep_env.plant.motion`) for the vector, single and fused paths;
- `filters`: the filters of model (3) on a straight road, for a vector and a single car;
- `roads`: the road's lookups, the corner test and the vector filter on a curved road;
- `quadratic`: the filters designed on the tyre model;
- `every_instant`: the every-instant filter of one car on a straight road, with its options.

``agents.evaluation.fused`` builds the fused evaluation on the same registrations. The names
below are the ones callers use; each module's doc says more.
"""

from lanekeep_env.compiled import twins as twins  # registers what the kernels call
from lanekeep_env.compiled.filters import batch_filter, single_filter, single_filter_of
from lanekeep_env.compiled.periods import (
    batch_period,
    period_rule,
    single_period,
    vector_period_rule,
)
from lanekeep_env.compiled.records import (
    MOTION_SCALARS,
    hold_arrays,
    motion_arrays,
    motion_from_arrays,
    params_array,
    zoh_array,
)
from lanekeep_env.compiled.roads import (
    batch_curvature,
    batch_hold_offset,
    batch_road_filter,
    batch_road_margin,
    road_margin,
)
from lanekeep_env.compiled.threads import (
    CARS_PER_TASK,
    free_cores,
    kernel_threads,
    numba,
    require_numba,
)

__all__ = [
    "CARS_PER_TASK",
    "MOTION_SCALARS",
    "batch_curvature",
    "batch_filter",
    "batch_hold_offset",
    "batch_period",
    "batch_road_filter",
    "batch_road_margin",
    "free_cores",
    "hold_arrays",
    "kernel_threads",
    "motion_arrays",
    "motion_from_arrays",
    "numba",
    "params_array",
    "period_rule",
    "require_numba",
    "road_margin",
    "single_filter",
    "single_filter_of",
    "single_period",
    "vector_period_rule",
    "zoh_array",
]
