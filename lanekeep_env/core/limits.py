"""The env's defaults and the ranges it takes for its control period, steering limit and
episode length; the steering limit `u_max = tan(delta_max)` as the action space holds it."""

from __future__ import annotations

import math

import numpy as np

DEFAULT_DT = 0.01
DEFAULT_DELTA_MAX = math.pi / 4
DEFAULT_TIME_LIMIT = 10.0
DT_RANGE = (1e-4, 1.0)
"""Control periods the env takes, in s: 10 kHz to 1 Hz. What the sampled filter proves holds at
any period it accepts: on its model and while it is feasible, its barrier (for LCCBF,
`h_lc >= 0`) at the sample instants; between samples it is measured. The sampled LCCBF filter
warns beyond `min(xi, l/V)/2`, a rule drawn from measured periods, not a guarantee (see
`lanekeep_env.model.design.sampled_period_limit`)."""
DELTA_MAX_RANGE = (1e-3, math.radians(80.0))
"""Steering limits the env takes, in rad: from a milliradian (the reward divides by the limit)
to 80 degrees (beyond it tan(delta) runs off towards infinity)."""
DISTURBANCE_MAX = 10.0
"""The largest disturbance amplitude, and the largest bound a filter is given: 10 m/s of drift
or 10 rad/s of yaw."""
RATE_MAX = 100.0
"""The fastest steering rate limit, in rad/s (faster is no limit at all): the env's
``steer_rate_max`` and the every-instant filter's."""
TIME_LIMIT_MAX = 1e5
"""The longest episode, in s (a day and more)."""


def steering_limit(delta_max: float) -> float:
    """`u_max = tan(delta_max)` rounded to float32, the action space's bound, so that actions
    sampled from the space are never clipped.

    Args:
        delta_max: the steering limit, rad.

    Returns:
        `tan(delta_max)` as the nearest float32, dimensionless.
    """
    return float(np.float32(math.tan(delta_max)))
