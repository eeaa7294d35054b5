"""A set the rate-aware every-instant filter provably never leaves, and is never singular in.

The rate-aware filter (`rate_limit`) sends only commands within `xi r` of the steering, so
that the motor's limit never binds; but from some states no such command meets its conditions
(it is singular there), and which states those are is only measured. This module builds an
ellipsoid `E = {z : z' X z <= c}` of states `z = (y_R, psi, e)` and a linear *backup*
command `u = K z` such that, for every `z` in `E`, `K z` meets every condition the filter
asks, and a condition that keeps the state in `E`:

1. `h_E(z_{k+1}) >= exp(-gamma dt) h_E(z_k)` with `h_E(z) = c - z' X z`, a discrete-time CBF
   one hold ahead. `K` and `X` are a discrete LQR gain and its Riccati solution for model (3)
   under the hold, so `(Phi + Gamma K)' X (Phi + Gamma K) <= X`, and `K z` keeps `h_E` from
   falling (checked: the largest eigenvalue of that contraction is below 1).
2. `|K z - e| <= xi r` (the rate box) and `|K z| <= u_max`: a linear function `f' z` reaches at
   most `sqrt(c f' X^-1 f)` on `E`, which sizes `c`.
3. The filter's own barrier `B` and the lane's `h` at each instant `tau_j` of the hold, above
   their margins: `B` and `h` are `d - z'Qz` here (no linear term, checked), the state at
   `tau_j` under `K z` is `M_j z` with `M_j = Phi(tau_j) + Gamma(tau_j) K`, and
   `max over E of z' S z` is `c` times the largest eigenvalue of `X^-1/2 S X^-1/2`, which
   sizes `c` again. At the update itself `E` lies in `{B >= eps_B, h >= eps_h, |e| <= u_max}`.

The filter drops the set's condition where it leaves no command beside the others, so the
option never makes it singular; by the following, that happens only outside `E`. Every
condition holds for `K z`, so in `E` the intersection of the filter's intervals is not
empty and the filter is not singular; the command it sends keeps `h_E >= 0`, so the next
state is in `E` again; and by the rate-aware theorem `B >= 0` and `h >= 0` at every instant
(docs/guarantees.md, "An invariant set under the limit"). `c` is shrunk by `SAFETY` so that
rounding cannot empty an interval at `E`'s edge, and the set's own condition asks `h_E` a
hair (`SLACK c`) above its floor, so that rounding in its interval cannot carry the state out
of `E`; `K z` meets that too, as `SLACK` is below `1 - rho` and `1 - exp(-gamma dt)`.
Among a small grid of LQR weights (`WEIGHTS`), the ellipsoid of largest volume is taken.

The set is small beside S_lc ∩ S~ (measured by ``scripts/rate_limit.py``): it is what is
*proven* to be served, not all that is.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.ops import Components
from lanekeep_env.core.params import Params
from lanekeep_env.model import dynamics, rate_limit
from lanekeep_env.model.barriers import BarrierValue, lane_cbf
from lanekeep_env.model.gusts import NO_GUST
from lanekeep_env.model.hold_bounds import curvature_bound, quadratic_form

Array = NDArray[np.float64]
SAFETY = 1.0 - 1e-6
"""The share of the largest admissible level `c` that is kept: `K z` strictly inside every
condition, so that rounding cannot empty the filter's interval at the set's edge."""
SLACK = 1e-9
"""How far above its floor, in units of `c`, the set's condition keeps `h_E`: the interval's
ends carry rounding of about 1e-14 (`X`'s entries are in the hundreds), which would otherwise
land a command at an end a hair outside `E`. The backup `K z` meets it while `SLACK` is below
`1 - rho` and `1 - exp(-gamma dt)` (checked for each candidate)."""
WEIGHTS = tuple((state, effort) for state in (1e-3, 1e-2, 1e-1, 1.0) for effort in (0.1, 1.0, 10.0))
"""The LQR weights tried, `(w, R)`: state cost `S + w I` (`S` the own barrier's curvature,
`-Q`, clipped to its positive part) and command cost `R`."""
ORIGIN = np.zeros(3)
"""The set's barrier has no linear term: it is centred on the lane."""
RICCATI_STEPS = 100_000
"""The most iterations of the Riccati recursion (it converges in a few hundred here)."""


class InvariantSet(NamedTuple):
    """`E = {z : z' X z <= level}` and its backup gain `K` (`u = K z`)."""

    X: Array  # (3, 3), positive definite
    K: Array  # (3,)
    level: float  # c, > 0
    contraction: float  # the largest eigenvalue of X^-1/2 (Phi + Gamma K)' X (...) X^-1/2

    def value(self, state: Components) -> Any:
        """`h_E = c - z' X z` (`set_barrier`) of components: one state, or arrays of one
        shape."""
        return set_barrier(state, (self.X, self.level))

    def floor(self, now: Components, decay: float) -> Any:
        """The least `h_E` one hold ahead that the filter asks: `decay h_E(now) + SLACK c`."""
        return set_floor(self.value(now), decay, self.level)

    def contains(self, states: Array) -> NDArray[np.bool_]:
        """Whether each state `(..., 3)` lies in `E`."""
        z = np.asarray(states, dtype=np.float64)
        return np.asarray(self.value((z[..., 0], z[..., 1], z[..., 2])) >= 0.0)

    def sample(self, n: int, rng: np.random.Generator) -> Array:
        """`n` states uniform in `E`, `(n, 3)`."""
        direction = rng.standard_normal((n, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        radius = rng.uniform(0.0, 1.0, (n, 1)) ** (1.0 / 3.0)
        root = np.linalg.cholesky(np.linalg.inv(self.X / self.level))  # L L' = (X / c)^-1
        return np.asarray(radius * direction @ root.T)


def set_barrier(z: Components, form: tuple[Array, float]) -> Any:
    """`h_E = c - z' X z` at the components `z` for `form = (X, c)`, `X` symmetric: a
    barrier's signature, with the form for its `Params`. Written out, so that numpy and
    compiled code (`lanekeep_env.compiled.every_instant`) add the same terms in the same order."""
    X, level = form
    y, psi, e = z
    square = X[0, 0] * y * y + X[1, 1] * psi * psi + X[2, 2] * e * e
    cross = X[0, 1] * y * psi + X[0, 2] * y * e + X[1, 2] * psi * e
    return level - (square + 2.0 * cross)


def set_floor(h_now: Any, decay: float, level: float) -> Any:
    """`decay h_E(now) + SLACK c`: the least `h_E` one hold ahead the filter asks."""
    return decay * h_now + SLACK * level


def invariant_set(
    value: BarrierValue, p: Params, dt: float, count: int, u_max: float, rate: float
) -> InvariantSet:
    """The `InvariantSet` of the rate-aware every-instant filter on `value` (memoised on `p`);
    a ValueError where none of `WEIGHTS` leaves a set (see the module)."""
    key = ("rate invariant", value, dt, count, u_max, rate)
    return p.derived(key, _invariant_set, value, p, dt, count, u_max, rate)


def _invariant_set(
    value: BarrierValue, p: Params, dt: float, count: int, u_max: float, rate: float
) -> InvariantSet:
    Phi, Gamma = dynamics.zoh(p, dt)
    own = -quadratic_form(value, p).Q
    curvature, basis = np.linalg.eigh(own)
    positive = basis @ np.diag(np.maximum(curvature, 0.0)) @ basis.T
    best: InvariantSet | None = None
    for state_weight, effort in WEIGHTS:
        X, K = _riccati(Phi, Gamma, positive + state_weight * np.eye(3), effort)
        level = SAFETY * _largest_level(value, p, dt, count, u_max, rate, X, K)
        closed = Phi + np.outer(Gamma, K)
        contraction = _largest_eigenvalue(closed.T @ X @ closed, X)
        room = min(1.0 - contraction, -np.expm1(-p.gamma * dt))  # what K z leaves h_E
        if not (level > 0.0 and contraction < 1.0 and room > SLACK):
            continue
        X.setflags(write=False)  # memoised and shared by every filter of the design
        K.setflags(write=False)
        candidate = InvariantSet(X, K, float(level), float(contraction))
        if best is None or _volume(candidate) > _volume(best):
            best = candidate
    if best is None:
        raise ValueError(
            f"rate_invariant: no invariant set at dt={dt} s, steer_rate_max={rate} rad/s and "
            f"u_max={u_max} for this barrier"
        )
    return best


def _largest_level(
    value: BarrierValue,
    p: Params,
    dt: float,
    count: int,
    u_max: float,
    rate: float,
    X: Array,
    K: Array,
) -> float:
    """The largest `c` for which `K z` meets conditions 2 and 3 of the module on all of `E`."""
    inverse = np.linalg.inv(X)
    reach = p.xi * rate * (1.0 - rate_limit.ROUNDING)
    steering = np.array([0.0, 0.0, 1.0])
    levels = [
        reach**2 / ((K - steering) @ inverse @ (K - steering)),  # the rate box
        u_max**2 / (K @ inverse @ K),  # the command's limit
        u_max**2 / inverse[2, 2],  # the steering's, at the update
    ]
    decays = np.exp(-p.gamma * dt * np.arange(count + 1) / count)
    chord = (dt / count) ** 2 / 8.0
    for barrier, decaying in ((value, True), (lane_cbf, False)):
        form = _centred_form(barrier, p)
        margin = curvature_bound(barrier, p, dt, u_max, NO_GUST) * chord
        room = form.d - margin
        levels.append(room / _largest_eigenvalue(-form.Q, X))  # at the update
        for j in range(1, count + 1):
            Phi, Gamma = dynamics.zoh(p, dt * j / count)
            after = Phi + np.outer(Gamma, K)
            grown = after.T @ (-form.Q) @ after
            # B(M z) - eps >= decay (B(z) - eps), i.e. (1 - decay) room >= z'(grown - decay S)z;
            # the lane's floor does not decay: room >= z' grown z.
            decay = decays[j] if decaying else 0.0
            largest = _largest_eigenvalue(grown - decay * (-form.Q), X)
            if largest > 0.0:
                levels.append((1.0 - decay) * room / largest)
    return float(min(levels))


def _centred_form(barrier: BarrierValue, p: Params) -> Any:
    """The barrier's `(Q, q, d)`, refused where `q != 0`: the sizing takes `B = d - z'(-Q)z`."""
    form = quadratic_form(barrier, p)
    if np.any(np.abs(form.q) > 1e-12 * max(1.0, abs(form.d))):
        raise ValueError(
            "rate_invariant: the barrier has a linear term; the invariant set is built for "
            "barriers centred on the lane (d - z'Sz), such as LCCBF's and the lane's"
        )
    return form


def _riccati(Phi: Array, Gamma: Array, weight: Array, effort: float) -> tuple[Array, Array]:
    """The discrete LQR's Riccati solution `X` and gain `K` (`u = K z`), by the recursion."""
    X = weight.copy()
    for _ in range(RICCATI_STEPS):
        K = -(Gamma @ X @ Phi) / (effort + Gamma @ X @ Gamma)
        following = weight + Phi.T @ X @ Phi + np.outer(Phi.T @ X @ Gamma, K)
        following = (following + following.T) / 2.0
        done = np.max(np.abs(following - X)) <= 1e-14 * np.max(np.abs(X))
        X = following
        if done:
            break
    return X, -(Gamma @ X @ Phi) / (effort + Gamma @ X @ Gamma)


def _largest_eigenvalue(S: Array, X: Array) -> float:
    """The largest `lambda` with `S v = lambda X v`: `max z'Sz` over `z'Xz <= 1`."""
    root = np.linalg.cholesky(np.linalg.inv(X))  # L L' = X^-1
    return float(np.linalg.eigvalsh(root.T @ S @ root).max())


def _volume(s: InvariantSet) -> float:
    """`E`'s volume, up to the unit ball's: `c^(3/2) / sqrt(det X)`."""
    return float(s.level**1.5 / np.sqrt(np.linalg.det(s.X)))


def check_rate_invariant(
    who: str, flag: object, rate: float | None, bound: float, robust: object, preview: object
) -> bool:
    """``rate_invariant`` as a bool; a ValueError where it is given without ``steer_rate_max``
    or beside a disturbance bound, an ISSf term or a preview, which its set does not cover."""
    if not isinstance(flag, bool | np.bool_):
        raise TypeError(f"{who}: rate_invariant={flag!r}: must be a bool")
    if not flag:
        return False
    if rate is None:
        raise ValueError(
            f"{who}: rate_invariant=True builds the set the rate-aware filter serves: give "
            "steer_rate_max= (and instants=)"
        )
    beside = {"disturbance_bound": bound, "issf_epsilon": robust, "preview": preview}
    given = [name for name, value in beside.items() if value]
    if given:
        raise ValueError(
            f"{who}: rate_invariant=True is built on model (3) on a straight road without "
            f"disturbances; not beside {', '.join(given)}"
        )
    return True
