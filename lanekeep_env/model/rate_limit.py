"""A steering-rate limit the every-instant filter respects: commands the lagged steering follows
without ever turning faster than the motor can.

With `|d delta/dt| <= r` (the env's ``steer_rate_max``, rad/s) on top of the lag, the car is
model (3) only while the lag's rate stays within the limit: `e = tan(delta)`, so
`|de/dt| <= r (1 + e^2)`, and the lag asks `de/dt = (u - e)/xi`. Under a hold of `u`, `e` moves
monotonically from `e_k` towards `u`, so `|u - e(t)|` is largest at the update. A command with

    |u - e_k| <= xi r

therefore keeps `|de/dt| <= r <= r (1 + e^2)` over the whole hold: the limit never binds, the
car moves exactly as model (3), and the every-instant filter's theorem holds on the
rate-limited car too (docs/guarantees.md). The filter intersects its interval of commands with
`[e_k - xi r, e_k + xi r]` (`command_box`); where the intersection is empty it is singular and
sends the one-step filter's command, as without the limit, and the motor turns towards it as
fast as it can (clipped into the box, the command would turn it slower: measured, more cars
left the lane so).

What it costs is the set it can serve: a state whose barrier needs a larger steering change
than `xi r` in one update has no admissible command. That set is measured
(``scripts/rate_limit.py``); an ellipsoid inside it from which the filter, with
``rate_invariant=True``, is proven never singular is built by `rate_invariant`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.limits import RATE_MAX
from lanekeep_env.core.params import Params

Array = NDArray[np.float64]
ROUNDING = 1e-9
"""How far inside `xi r` the box ends: `e + xi r - e` may round above `xi r`, and a car whose
lag asks a hair more than its limit takes the substepped, not the exact, period."""


def command_box(e: Array, p: Params, rate: float) -> tuple[Array, Array]:
    """`(e - xi r, e + xi r)`, a hair (`ROUNDING`) inside: the commands whose lagged response
    stays within the rate `r` over a hold, from the steering `e` at the update."""
    reach = p.xi * rate * (1.0 - ROUNDING)
    return e - reach, e + reach


def check_rate(who: str, barrier: str, rate: object, count: object, p: Params) -> float | None:
    """The rate `steer_rate_max` a filter respects (rad/s, in `(0, RATE_MAX]`), or None; a
    ValueError where it is given without `instants`, to the lag-free CBF, or to a filter whose
    model has no lag (its box `xi r` would be empty)."""
    if rate is None:
        return None
    rate = checks.in_range("steer_rate_max", rate, 0.0, RATE_MAX, "rad/s")
    if count is None:
        raise ValueError(f"{who}: steer_rate_max={rate} needs instants= (e.g. 16)")
    if barrier == "cbf":
        raise ValueError(
            f"{who}: steer_rate_max={rate} limits the lagged steering, and the lag-free CBF "
            "models no lag; use lccbf, bscbf or hocbf"
        )
    if p.xi <= 0.0:
        raise ValueError(
            f"{who}: steer_rate_max={rate} limits the lagged steering, and the filter's model "
            f"has no lag (xi={p.xi}); give it the car's lag"
        )
    return rate
