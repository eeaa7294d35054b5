"""The every-instant filter of any lagged linear car: its own barrier and the lane's >= 0 at every
instant of the hold, built for the tyre model by `lanekeep_env.model.tyre_instants`.

A lagged linear car ``dz/dt = M z + N u + E d``, with the command ``u`` and a disturbance ``d``
held over each hold, is a time ``tau`` after an update at
``z(tau) = Phi(tau) z + Gamma(tau) u + Gamma_d(tau) d`` (`lanekeep_env.core.linalg.discretise`).
A barrier quadratic in the state, ``B(z) = z^T H z + g^T z + c`` with ``H`` negative
semi-definite (every barrier built here), is then concave in ``u`` and in ``d`` at each instant
``tau_j = j delta``, ``delta = dt / count``: each condition keeps an interval of commands
(`every_instant.concave_interval`), is asked at ``d = D`` and ``d = -D`` (its least value over
``|d| <= D`` lies at one of them), and ``u_d`` is clipped into the intersection.

**Between the instants**, state by state. Along the hold ``dz/dt = e^(M tau) w`` with
``w = M z + N u + E d``, so ``B'' = 2 z'^T H z' + (2 H z + g)^T M z'`` is, at each instant, a
quadratic in ``(u, d)`` whose largest size over the box ``|u| <= u_max``, ``|d| <= D`` has a
closed form (`hold_bounds_linear.largest_on_box`: corners, the stationary points of the edges
and of the inside).
Between two instants ``B''`` moves by at most ``delta / 2`` times a bound ``T`` on ``|B'''|``
from the nearer one (`hold_bounds_linear.third_derivative_bound`: norms, in coordinates
balanced by `hold_bounds_linear.balancing`, and ``G``, a bound on ``|e^(M tau)|`` over the
hold, `hold_bounds_linear.growth`). So ``C_j``, the larger of the two instants' sizes plus
``delta T / 2``, bounds ``|B''|`` between ``tau_j`` and ``tau_(j+1)``, and ``B`` lies there at
most ``eps_j = C_j delta^2 / 8`` below its chord (`Margins`). The filter asks:

* between the update and the first instant, the Taylor bound
  ``B(z) + tau_1 B'(0) - C_0 tau_1^2 / 2 >= 0`` (``B'(0) = grad B . w``: linear in ``u``, its
  disturbance's part at its worst), which with ``B(z) >= 0`` keeps ``B >= 0`` there (the bound
  is concave in ``tau``);
* at each instant ``tau_j``, ``j = 1 .. count``, ``B >= m_j``, the larger ``eps`` of the two
  intervals it bounds (``eps_(j-1)`` and ``eps_j``; none for the first interval, which the
  Taylor bound keeps, and none after the last, which is the next hold's first), for the lane's
  barrier ``h``; and ``B >= m_j + exp(-gamma tau_j) max(B(z) - m_j, 0)`` for the own barrier
  (without a buffer, below), which at the hold's end is the sampled condition on
  ``B - m_count``. Each interval after the first then has both ends at least its ``eps`` above
  0, so ``B >= 0`` all along it; and the next hold starts with ``B >= 0``.

**Proven** (docs/linear_plants.md, "Every instant of the hold"): on the filter's own linear
model, under any disturbance within ``D`` held over each hold, from a state with ``B >= 0`` and
``h >= 0``, while the filter is feasible at every update, ``B >= 0`` and ``h >= 0`` at every
instant of every hold. With a steering-rate limit ``r`` the command stays within ``xi r`` of
the lagged steering (`rate_limit.command_box`), so the lagged steering never turns faster than
``r``, the motor's limit never binds, and the theorem holds on the rate-limited car too.
Nothing proves feasibility: where no admissible command meets every condition the filter sends
the one-step sampled filter's command and reports ``singular``.

**The buffer** ``buffer`` (the tyre-model LCCBF's under a disturbance bound,
`tyre_instants.lccbf_buffer`) lifts the level the own barrier's floor decays to, as model (3)'s
robust LCCBF keeps ``h_lc`` above ``eps + c_D``: at ``tau_j`` the floor is ``m_j + max(buffer +
exp(-gamma tau_j) (B(z) - m_j - buffer), 0)``, which decays towards ``m_j + buffer`` from above
and rises towards it at the same rate from below, never below ``m_j``. It only raises floors,
so the theorem above holds with it; what it buys is feasibility, which is measured.

**The input-to-state-safe term** (`issf`, for a disturbance whose bound the filter is not
given), as on model (3): the own barrier's floor at ``tau_j`` rises by
``(1 - exp(-gamma tau_j)) / gamma * (grad B(z) . E)^2 / eps(B(z))``, the term held over the
hold. What it keeps under gusts is measured (``scripts/tyre_filters.py --parts remedies``),
not proven.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core.linalg import discretise
from lanekeep_env.core.params import Params
from lanekeep_env.model import issf, rate_limit
from lanekeep_env.model.every_instant import concave_interval
from lanekeep_env.model.hold_bounds_linear import (
    ThirdBound,
    largest_on_box,
    third_bound,
    third_derivative_bound,
)
from lanekeep_env.model.issf import Issf
from lanekeep_env.model.linear import (
    Matrix,
    QuadraticBarrier,
    quadratic_gradient,
    quadratic_value,
)
from lanekeep_env.model.linear_filter import QuadraticFilter
from lanekeep_env.model.safety import FilterOutput

Array = NDArray[np.float64]


class Grid(NamedTuple):
    """The hold at ``tau_k = k delta``, ``k = 0 .. count``: ``e^(M tau_k)`` ``(K, n, n)``,
    ``Gamma`` and ``Gamma_d`` ``(K, n)``, the decay ``exp(-gamma tau_k)``, and the parts of
    ``B''`` that no state changes: ``dz/dt``'s and ``z``'s response to ``(u, d)``, ``(K, n, 2)``."""

    Phi: Array
    Gamma: Array
    Gamma_d: Array
    decay: Array
    rate_response: Array
    state_response: Array


class Curvatures(NamedTuple):
    """One barrier's terms: ``(H, g, c)``; its ``u^2`` coefficient at each instant; and its
    ``B''`` at each instant ``tau_k`` as ``v^T second v + (z^T linear + offset) . v + z^T
    form z + vector . z`` in the held ``v = (u, d)`` and the state ``z`` at the update
    (``(K, 2, 2)``, ``(K, n, 2)``, ``(K, 2)``, ``(K, n, n)``, ``(K, n)``): every state's part
    of ``B''`` is linear in ``z`` there (``z(tau) = e^(M tau) z + ...``)."""

    H: Array
    g: Array
    c: float
    in_u: Array
    second: Array
    linear: Array
    offset: Array
    form: Array
    vector: Array


class Margins(NamedTuple):
    """A barrier's margins at each state: ``taylor = C_0 tau_1^2 / 2`` ``(N,)``, the first
    interval's; ``chord = C_j delta^2 / 8`` ``(N, count - 1)`` for the intervals between
    ``tau_j`` and ``tau_(j+1)``, ``j >= 1``; and ``floors`` ``(N, count)``, what the barrier
    must keep at each instant ``tau_1 .. tau_count``: the larger chord margin of the two
    intervals it bounds (0 where it bounds none, at ``count = 1``)."""

    taylor: Array
    chord: Array
    floors: Array


@dataclass(frozen=True, eq=False)
class LinearEveryInstant:
    """The every-instant filter of the sampled filter ``own`` (its barrier, model and hold; its
    command is the fallback) and of the lane's barrier ``lane`` in the same states, at
    ``count`` instants of the hold, under a disturbance of bound ``bound`` along the column
    ``disturbance`` (``E``), within the steering-rate box of ``rate`` (rad/s, on the lag state
    ``lag_index``, with the lag of ``params``; None: none), with the input-to-state-safe term
    ``robust`` on that column (None: none), and the own barrier's floor decaying to its margin
    plus ``buffer`` (>= 0, `tyre_instants.lccbf_buffer`; see the module)."""

    own: QuadraticFilter
    lane: QuadraticBarrier
    count: int
    disturbance: Matrix
    bound: float
    rate: float | None
    params: Params
    lag_index: int
    robust: Issf | None = None
    buffer: float = 0.0
    grid: Grid = field(init=False, repr=False)
    barriers: tuple[Curvatures, Curvatures] = field(init=False, repr=False)
    third: ThirdBound = field(init=False, repr=False)

    def __post_init__(self) -> None:
        f = self.own
        if f.dt is None:
            raise ValueError("the every-instant filter is the sampled filter's: give it a hold")
        if not (np.isfinite(self.buffer) and self.buffer >= 0.0):
            raise ValueError(f"buffer={self.buffer}: must be finite and >= 0")
        times = f.dt * np.arange(self.count + 1) / self.count
        inputs = np.column_stack([f.N, self.disturbance])
        scaled = times[:, None, None]
        Phi, Gammas = discretise(f.M[None] * scaled, inputs[None] * scaled, 1.0)
        rates = Phi @ inputs  # dz/dt's response to (u, d): e^(M tau) [N E]
        grid = Grid(Phi, Gammas[..., 0], Gammas[..., 1], np.exp(-f.gamma * times), rates, Gammas)
        object.__setattr__(self, "grid", grid)
        forms = ((f.H, f.g, f.c), (self.lane.Q, self.lane.q, self.lane.d))
        terms = tuple(self._curvatures(*form) for form in forms)
        object.__setattr__(self, "barriers", terms)
        drives = ((f.N, f.u_max), (self.disturbance, self.bound))
        third = third_bound(f.M, drives, f.dt, tuple((H, g) for H, g, _ in forms))
        object.__setattr__(self, "third", third)

    def _curvatures(self, H: Array, g: Array, c: float) -> Curvatures:
        """A barrier's `Curvatures`; a ValueError where it is not concave in ``u`` or ``d`` at
        an instant."""
        grid, M = self.grid, self.own.M
        in_u = np.einsum("ka,ab,kb->k", grid.Gamma, H, grid.Gamma)[1:]
        in_d = np.einsum("ka,ab,kb->k", grid.Gamma_d, H, grid.Gamma_d)[1:]
        if not (np.all(in_u < 0.0) and np.all(in_d <= 0.0)):
            raise ValueError("a barrier at an instant of the hold is not concave in u and d")
        R, G, E = grid.rate_response, grid.state_response, grid.Phi  # (K, n, 2), (K, n, n)
        EM = E @ M  # z'(tau) at v = 0 is E M z, z(tau) is E z
        swap = np.swapaxes
        # B'' = 2 z'^T H z' + (2 H z + g)^T M z', with z' = E M z + R v, z = E z + G v:
        cross = swap(G, 1, 2) @ H @ M @ R
        second = 2.0 * swap(R, 1, 2) @ H @ R + cross + swap(cross, 1, 2)
        linear = 4.0 * swap(EM, 1, 2) @ H @ R + 2.0 * swap(E, 1, 2) @ H @ M @ R
        linear += 2.0 * swap(EM, 1, 2) @ M.T @ H @ G
        offset = (g @ M) @ R
        mixed = swap(E, 1, 2) @ H @ M @ EM
        form = 2.0 * swap(EM, 1, 2) @ H @ EM + mixed + swap(mixed, 1, 2)
        vector = (g @ M) @ EM
        return Curvatures(H, g, float(c), in_u, second, linear, offset, form, vector)

    def apply(self, z: ArrayLike, u_d: Any) -> tuple[Any, FilterOutput]:
        """``(B(z), filter output)`` for one state ``(n,)`` and a float ``u_d``, or a batch
        ``(N, n)`` and ``(N,)``: ``u_d`` clipped into the commands that keep both barriers
        above their margins at every instant (see the module)."""
        batch = np.atleast_2d(np.asarray(z, dtype=float))
        wanted = np.broadcast_to(np.asarray(u_d, dtype=float), batch.shape[:1])
        b_now = np.asarray(self.own.value(batch), dtype=float)
        low, high, feasible = self.kept(batch, b_now)
        u_max = self.own.u_max
        if self.rate is not None:
            e = batch[:, self.lag_index]
            reach_low, reach_high = rate_limit.command_box(e, self.params, self.rate)
            low, high = np.maximum(low, reach_low), np.minimum(high, reach_high)
        low, high = np.maximum(low, -u_max), np.minimum(high, u_max)
        feasible &= low <= high
        u_saturated = np.clip(wanted, -u_max, u_max)
        u = np.clip(u_saturated, low, np.maximum(low, high))
        if not np.all(feasible):  # the one-step filter's command, only where it is sent
            u = np.where(feasible, u, self.own.apply(batch, wanted)[1].u)
        active, singular = u != u_saturated, ~feasible
        if np.ndim(z) == 1:
            return float(b_now[0]), FilterOutput(float(u[0]), bool(active[0]), bool(singular[0]))
        return b_now, FilterOutput(u, active, singular)

    def kept(self, z: Array, b_now: Array) -> tuple[Array, Array, NDArray[np.bool_]]:
        """``(low, high, feasible)`` of the conditions of the module at the states ``(N, n)``
        with own barrier ``b_now``: both barriers, every instant, both extremes of ``d``."""
        grid, drift = self.grid, z @ self.own.M.T
        free = np.swapaxes(z @ np.swapaxes(grid.Phi[1:], 1, 2), 0, 1)  # (N, count, n): u = d = 0
        low, high = np.full(len(z), -np.inf), np.full(len(z), np.inf)
        feasible = np.ones(len(z), dtype=bool)
        for index, terms in enumerate(self.barriers):
            margins = self.margins(terms, z)
            floors = margins.floors
            if index == 0:  # the own barrier decays towards its margin and buffer
                over = b_now[:, None] - floors - self.buffer  # B(z) - m_j - buffer
                floors = floors + np.maximum(self.buffer + grid.decay[1:] * over, 0.0)
                floors = floors + self._issf_rise(z, b_now)
            first = self._first_interval(terms, z, drift, margins.taylor)
            for below, above, ok in (first, *self._at_instants(terms, free, floors)):
                low, high = np.maximum(low, below), np.minimum(high, above)
                feasible &= ok
        return low, high, feasible

    def _issf_rise(self, z: Array, b_now: Array) -> Array | float:
        """How far the input-to-state-safe term raises the own barrier's floor at each instant
        ``(N, count)``: ``(1 - exp(-gamma tau_j)) / gamma * (grad B . E)^2 / eps(B)``; 0
        without it."""
        if self.robust is None:
            return 0.0
        f = self.own
        slope = quadratic_gradient(f.H, f.g, z) @ self.disturbance
        with np.errstate(divide="ignore", over="ignore"):  # far outside: eps(B) underflows
            rate = issf.term(slope, b_now, self.robust.epsilon, self.robust.lam)
        return issf.rise(self.grid.decay[1:], f.gamma, rate[:, None])

    def margins(self, terms: Curvatures, z: Array) -> Margins:
        """The barrier's `Margins` at the states ``(N, n)`` (see the module)."""
        f = self.own
        linear = np.swapaxes(z @ terms.linear, 0, 1) + terms.offset  # (N, K, 2)
        constant = np.einsum("kna,na->nk", z @ terms.form, z) + z @ terms.vector.T
        largest = largest_on_box(terms.second, linear, constant, f.u_max, self.bound)
        hold = float(f.dt)  # type: ignore[arg-type]  # __post_init__: a hold
        delta = hold / self.count
        index = 0 if terms is self.barriers[0] else 1
        slack = delta / 2.0 * third_derivative_bound(self.third, index, z, hold)
        over = np.maximum(largest[:, :-1], largest[:, 1:]) + slack[:, None]  # C_j, j = 0..
        chord = over[:, 1:] * delta * delta / 8.0  # the intervals after the first
        floors = np.zeros((len(z), self.count))
        floors[:, :-1] = chord  # instant j opens interval j
        floors[:, 1:] = np.maximum(floors[:, 1:], chord)  # and closes interval j - 1
        return Margins(over[:, 0] * delta * delta / 2.0, chord, floors)

    def _first_interval(
        self, terms: Curvatures, z: Array, drift: Array, taylor: Array
    ) -> tuple[Array, Array, NDArray[np.bool_]]:
        """The commands with ``B(z) + tau_1 B'(0) - C_0 tau_1^2 / 2 >= 0``: linear in ``u``."""
        tau = self.own.dt / self.count  # type: ignore[operator]
        gradient = quadratic_gradient(terms.H, terms.g, z)
        b_now = quadratic_value(terms.H, terms.g, terms.c, z)
        worst_gust = np.abs(gradient @ self.disturbance) * self.bound
        a0 = b_now + tau * (np.einsum("na,na->n", gradient, drift) - worst_gust) - taylor
        a1 = tau * (gradient @ self.own.N)
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.where(a1 != 0.0, -a0 / a1, 0.0)
        low = np.where(a1 > 0.0, root, -np.inf)
        high = np.where(a1 < 0.0, root, np.inf)
        return low, high, (a1 != 0.0) | (a0 >= 0.0)

    def _at_instants(
        self, terms: Curvatures, free: Array, floors: Array
    ) -> list[tuple[Array, Array, NDArray[np.bool_]]]:
        """The commands keeping the barrier above ``floors`` at every instant, at both ends of
        the disturbance: concave quadratics in ``u``."""
        grid, out = self.grid, []
        for shift in (self.bound, -self.bound) if self.bound else (0.0,):
            at = free + shift * grid.Gamma_d[1:]
            value = quadratic_value(terms.H, terms.g, terms.c, at)
            slope = np.sum(quadratic_gradient(terms.H, terms.g, at) * grid.Gamma[1:], axis=-1)
            with np.errstate(divide="ignore", invalid="ignore"):  # a root at infinity is one
                below, above, ok = concave_interval(terms.in_u, slope, value - floors)
            out.append((below.max(axis=1), above.min(axis=1), ok.all(axis=1)))
        return out
