"""Per-episode statistics of an evaluation, accumulated step by step by one pure function.

`accumulate` takes the statistics so far and what one step did, for one episode (floats)
or for a batch (``(N,)`` arrays), and returns the statistics after it. Both evaluation paths call
it: the numpy path on arrays after each vector-env step, the fused path compiled by numba, one
episode at a time inside its loop. A new statistic is one field here, one line of
`accumulate` and one entry of `summary`.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from lanekeep_env.core import ops
from lanekeep_env.core.ops import Flag, Scalar

Z_95 = 1.959963984540054
_SQRT3 = math.sqrt(3.0)
_ARCTAN_SERIES = tuple((-1.0) ** k / (2 * k + 1) for k in reversed(range(12)))
"""The Taylor coefficients of arctan r = sum (-1)^k r^(2k+1) / (2k+1), highest first."""


def steering_angle(e: Scalar) -> Scalar:
    """``delta = arctan(e)`` in radians, within 4 ulp of ``math.atan`` (tested).

    Two exact identities bring ``|e|`` into ``|r| <= tan(pi/12)``, where 12 terms of the Taylor
    series converge to double precision: ``arctan x = pi/2 - arctan(1/x)`` for ``x > 1``, and
    ``arctan t = pi/6 + arctan((sqrt(3) t - 1)/(sqrt(3) + t))``. Written with selects and no
    library call, so that a compiled loop over episodes runs it in SIMD lanes, where a call to
    the C library's ``atan`` would cost as much as the rest of a step.
    """
    a = ops.absolute(e)
    inverted = a > 1.0
    t = ops.select(inverted, 1.0 / ops.maximum(a, 1.0), a)  # the maximum keeps 1/0 out of it
    shifted = t > 2.0 - _SQRT3  # tan(pi/12)
    r = ops.select(shifted, (_SQRT3 * t - 1.0) / (_SQRT3 + t), t)
    r2 = r * r
    series = r2 * 0.0
    for c in _ARCTAN_SERIES:
        series = series * r2 + c
    angle = r * series
    angle = ops.select(shifted, math.pi / 6.0 + angle, angle)
    angle = ops.select(inverted, math.pi / 2.0 - angle, angle)
    return ops.select(e < 0.0, -angle, angle)


class EpisodeStats(NamedTuple):
    """What an episode did so far. Angles in radians; ``delta`` is the last steering angle."""

    violated: Flag  # a corner of the box crossed a lane boundary
    singular: Flag  # the filter found no admissible command meeting its condition
    steps: Any  # control periods run (int, or int64 array)
    active_steps: Any  # periods in which the filter changed the command
    max_abs_e: Scalar  # max |e| over the states after each update: tan of the max |delta|
    sum_abs_delta: Scalar  # of |delta| = |arctan e| after each update
    sum_abs_rate: Scalar  # of |d delta / dt|, the mean rate over each update
    min_h: Scalar  # of the lane CBF (13), over the initial state and every state after
    final_abs_y: Scalar  # |y_R| at the end
    sum_tracking_error: Scalar  # of |y_R - y_ref| after each update; y_ref = 0 for center
    delta: Scalar  # the steering angle after the last update


def start(h: Scalar, e: Scalar, y: Scalar) -> EpisodeStats:
    """The statistics of episodes that start with lane CBF ``h``, steering ``e`` and ``y_R``."""
    zero = h * 0.0  # 0.0, or zeros shaped like a batch
    never = zero < zero  # False, or all False, without a branch on the type
    count = ops.select(never, 1, 0)  # an int, or int64 zeros
    return EpisodeStats(
        never, never, count, count, zero, zero, zero, h, ops.absolute(y), zero, steering_angle(e)
    )


def accumulate(
    s: EpisodeStats,
    alive: Flag,
    violation: Flag,
    singular: Flag,
    active: Flag,
    after: tuple[Scalar, Scalar, Scalar, Scalar],
    dt: float,
) -> EpisodeStats:
    """The statistics after one more step; episodes that had ended (``alive`` False) keep theirs.

    ``after`` is ``(h, y_R, e, tracking error)`` after the step. Written with selects, no
    branches, so that a compiled loop over episodes vectorises.
    """
    h, y, e, error = after
    delta = steering_angle(e)
    return EpisodeStats(
        s.violated | (alive & violation),
        s.singular | (alive & singular),
        s.steps + alive,
        s.active_steps + (alive & active),
        ops.select(alive, ops.maximum(s.max_abs_e, ops.absolute(e)), s.max_abs_e),
        s.sum_abs_delta + ops.select(alive, ops.absolute(delta), 0.0),
        s.sum_abs_rate + ops.select(alive, ops.absolute(delta - s.delta) * (1.0 / dt), 0.0),
        ops.select(alive, ops.minimum(s.min_h, h), s.min_h),
        ops.select(alive, ops.absolute(y), s.final_abs_y),
        s.sum_tracking_error + ops.select(alive, error, 0.0),
        ops.select(alive, delta, s.delta),
    )


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval for a binomial proportion (95% by default).

    Written out because the core install has no statistics package (scipy's
    ``binomtest(...).proportion_ci(method="wilson")`` gives the same numbers).
    """
    if trials <= 0:
        raise ValueError(f"trials={trials}: must be positive")
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    low = 0.0 if successes == 0 else centre - half  # exact at the ends, where round-off is not
    high = 1.0 if successes == trials else centre + half
    return low, high


def summary(s: EpisodeStats) -> dict[str, float | int]:
    """The statistics of a batch of episodes reduced to one row (angles in degrees)."""
    n, violations = int(np.size(s.violated)), int(np.sum(s.violated))
    low, high = wilson_interval(violations, n)
    total_steps = int(np.sum(s.steps))
    return {
        "violations": violations,
        "violation_rate": violations / n,
        "ci_low": low,
        "ci_high": high,
        "singular_rate": float(np.mean(s.singular)),
        "max_abs_delta_deg": math.degrees(math.atan(float(np.max(s.max_abs_e)))),
        "mean_abs_delta_deg": math.degrees(float(np.sum(s.sum_abs_delta)) / total_steps),
        "mean_abs_steering_rate_deg_s": math.degrees(float(np.sum(s.sum_abs_rate)) / total_steps),
        "filter_active_fraction": float(np.sum(s.active_steps)) / total_steps,
        "min_h": float(np.min(s.min_h)),
        "mean_final_abs_y": float(np.mean(s.final_abs_y)),
        "mean_tracking_error": float(np.sum(s.sum_tracking_error)) / total_steps,
    }
