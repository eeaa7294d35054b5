"""The tunable input-to-state-safe term (Alan, Taylor, He, Orosz and Ames, "Safe controller
synthesis with tunable input-to-state safe control barrier functions", IEEE Control Systems
Letters, 2022), for a disturbance whose bound the filter is not given.

A disturbance `d` on a channel enters model (3) as `dx/dt = f(x) + g u + E d` (`E` the unit
vector of `y_R` for the lateral velocity, of `psi` for the yaw rate). For a barrier `B`, the
condition

    dB/dt (d = 0) >= -gamma B + (L_E B)^2 / eps(B),    eps(B) = eps_0 exp(lam B),    (ISSf)

with `L_E B = dB/dx . E`, gives along the disturbed motion
`dB/dt >= -gamma B + (L_E B)^2 / eps - |L_E B| |d| >= -gamma B - eps(B) |d|^2 / 4` (completing
the square). So where `|d| <= D` (unknown to the filter), `B` cannot fall below `B*(D)`, the root
of `gamma B + eps_0 exp(lam B) D^2 / 4 = 0` (`invariant_floor`): the set `{B >= B*(D)}` is
forward invariant, in continuous time, on model (3); at `lam = 0`, `B* = -eps_0 D^2 / (4 gamma)`.
`lam > 0` shrinks `eps` below the boundary and so `B*`'s depth; `eps_0` trades the filter's
activity in the undisturbed lane for that depth.

The every-instant filter enforces it sampled: at each instant `tau_j` of the hold its own floor
rises by `(1 - exp(-gamma tau_j)) / gamma * (L_E B(x_k))^2 / eps(B(x_k))`, the term held over the
hold. What that keeps under the zero-order hold, and what it keeps of the lane's `h`, is measured
(``scripts/issf.py``), not proven.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.ops import Components
from lanekeep_env.model.vehicle import CHANNELS

Array = NDArray[np.float64]
EPSILON_RANGE = (1e-6, 1e6)
"""The gains `eps_0` a filter takes (s/m^2 on the lateral velocity, s on the yaw rate)."""
LAMBDA_MAX = 1e3
"""The largest `lam` a filter takes (per unit of B): at `B <= d` (0.054 at Table I) far beyond
what shapes `eps`, and far below where `exp(lam B)` would overflow."""


class Issf(NamedTuple):
    """The term's gains: `eps(B) = epsilon exp(lam B)`, on the disturbance's `channel`."""

    epsilon: float
    lam: float = 0.0
    channel: str = "lateral_velocity"


def channel_index(channel: str) -> int:
    """The state component a disturbance on `channel` drives: 0 (`y_R`) on the lateral
    velocity, 1 (`psi`) on the yaw rate."""
    return 0 if channel == CHANNELS[0] else 1


def channel_slope(Q: Array, q: Array, z: Components, index: int) -> Any:
    """`L_E B = dB/dx . E`, the entry `index` (`channel_index`) of the gradient `2 Q x + q` of
    the barrier's quadratic form at the components `z`, written out so that numpy and compiled
    code add the same terms in the same order."""
    return 2.0 * (Q[0, index] * z[0] + Q[1, index] * z[1] + Q[2, index] * z[2]) + q[index]


def term(slope: Any, b_now: Any, epsilon: float, lam: float) -> Any:
    """`(L_E B)^2 / eps(B)`, 1/s, `eps(B) = epsilon exp(lam B)`: how fast the floor rises over
    the hold."""
    return slope * slope / (epsilon * np.exp(lam * b_now))


def rise(decay: Any, gamma: float, rate: Any) -> Any:
    """`(1 - exp(-gamma tau)) / gamma * rate`: how far the floor of a barrier decaying at
    `gamma` rises by `tau` (``decay = exp(-gamma tau)``) under the `term` ``rate``, held."""
    return (1.0 - decay) / gamma * rate


def invariant_floor(bound: float, issf: Issf, gamma: float) -> float:
    """`B*(D) <= 0`: the root of `gamma B + eps_0 exp(lam B) D^2 / 4`, which increases in `B`,
    is at most 0 at `-eps_0 D^2 / (4 gamma)` (the root at `lam = 0`) and positive at 0: found by
    bisection between them."""
    deepest = -issf.epsilon * bound * bound / (4.0 * gamma)
    low, high = deepest, 0.0
    for _ in range(200):
        middle = (low + high) / 2.0
        value = gamma * middle + issf.epsilon * math.exp(issf.lam * middle) * bound * bound / 4.0
        low, high = (low, middle) if value > 0.0 else (middle, high)
    return (low + high) / 2.0


def check_issf(
    who: str, epsilon: object, lam: object, channel: str, count: object, bound: float
) -> Issf | None:
    """The term a filter is given, or None where `epsilon` is None; a ValueError where it is
    given without `instants` or beside a known `disturbance_bound` (one or the other)."""
    lam = checks.in_range("issf_lambda", lam, 0.0, LAMBDA_MAX, "", low_open=False)
    if epsilon is None:
        if lam:
            raise ValueError(f"{who}: issf_lambda={lam!r} needs issf_epsilon")
        return None
    epsilon = checks.in_range("issf_epsilon", epsilon, *EPSILON_RANGE, "", low_open=False)
    if count is None:
        raise ValueError(f"{who}: issf_epsilon={epsilon} needs instants= (e.g. 16)")
    if bound:
        raise ValueError(
            f"{who}: issf_epsilon={epsilon} is for a disturbance of unknown bound; "
            f"disturbance_bound={bound} gives one: give one or the other"
        )
    return Issf(epsilon, lam, checks.choice("disturbance_channel", channel, CHANNELS))
