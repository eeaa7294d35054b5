"""One control period of a plant-option car under a zero-order hold of ``u`` and ``d``.

* **Exact** where the car is linear: model (3) and the dynamic model, with a disturbance, are
  linear time-invariant, so one period is ``z+ = Phi z + Gamma [u, d]`` from a matrix
  exponential (`lanekeep_env.model.vehicle.discretise`), whatever the lag or the tyres.
* **In substeps** of at most `SUBSTEP` for a car whose steering-rate limit binds in the
  period, and for the kinematic model (1). In each substep of length ``h``:

  - the steering ``e`` moves exactly as the slower of the lag, ``e -> u + (e - u) exp(-h/xi)``,
    and the rate limit, ``delta -> delta +- steer_rate_max h`` with ``e = tan(delta)``: by the
    tangent's addition formula ``tan(atan(e) + c) = (e + tan c) / (1 - e tan c)``, with
    ``tan(steer_rate_max h)`` taken once (`FlatMotion.ramp`), so that no substep takes a
    tangent or an arctangent and compiled code vectorises it;
  - the rest of the car (``y_R``, ``psi`` and the chassis ``v, r``) moves exactly, by the matrix
    exponential of its own equations, for ``e`` linear between its two ends (a first-order
    hold, second order in ``h``);
  - the kinematic model adds ``V (sin(psi) - psi)`` to ``dy_R/dt`` by the trapezoid rule.

  Short lags and stiff tyres are so taken exactly, and the scheme is stable for any of them
  (explicit RK4 at 1 ms was not, below a lag of 0.4 ms or with stiff tyres). A car whose limit
  cannot bind in the period (the lag's fastest rate, at its start, is within the limit at the
  smallest ``|e|`` it passes) takes the exact step.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import ops
from lanekeep_env.core.linalg import affine as affine  # re-exported: the period's sums
from lanekeep_env.core.linalg import row_dot as row_dot
from lanekeep_env.model import vehicle
from lanekeep_env.model.vehicle import CHANNELS

Array = NDArray[np.float64]
SUBSTEP = 1e-3
"""The longest substep, in s."""


class Motion(NamedTuple):
    """One period of the plant for one car or N (``per_car``: a leading axis on every array).

    ``Phi``, ``Gamma``: the exact period (None for the kinematic model). ``hold_*``: a substep's
    exact response of the car but ``e`` (state index 2) to its state, to ``e`` at the substep's
    start, to ``e``'s slope and to ``d``."""

    Phi: Array | None
    Gamma: Array | None
    hold_state: Array
    hold_start: Array
    hold_slope: Array
    hold_disturbance: Array
    xi: Array
    V: Array
    rate: float | None
    kinematic: bool
    substeps: int
    per_car: bool

    def rows(self, rows: NDArray[np.intp]) -> Motion:
        """The motion of the cars ``rows`` (itself if all cars share one)."""
        if not self.per_car:
            return self
        taken: dict[str, Any] = {
            name: value[rows]
            for name, value in self._asdict().items()
            if isinstance(value, np.ndarray)
        }
        return self._replace(**taken)

    def with_rows(self, rows: NDArray[np.intp], other: Motion) -> Motion:
        """This per-car motion with the cars ``rows`` taking ``other``'s (one per row)."""
        fields: dict[str, Any] = {}
        for name, value in self._asdict().items():
            if isinstance(value, np.ndarray):
                value = value.copy()
                value[rows] = getattr(other, name)
                fields[name] = value
        return self._replace(**fields)


def motion(plant: Any, car: Any, tyres: Any, dt: float) -> Motion:
    """The `Motion` of ``car`` (a Params, or a ParamsRecord of arrays) on ``tyres`` for
    the plant options ``plant`` (`lanekeep_env.plant.Plant`)."""
    channel = plant.disturbance.channel if plant.disturbance else CHANNELS[0]
    A, B = vehicle.continuous_model(car, tyres, channel)
    kinematic = plant.model == "kinematic"
    Phi, Gamma = (None, None) if kinematic else vehicle.discretise(A, B, dt)
    substeps = substeps_of(dt)
    hold = _first_order_hold(A, B, dt / substeps)
    xi, V = np.asarray(car.xi, dtype=np.float64), np.asarray(car.V, dtype=np.float64)
    return Motion(
        Phi, Gamma, *hold, xi, V, plant.steer_rate_max, kinematic, substeps, per_car=A.ndim == 3
    )


def substeps_of(dt: float) -> int:
    """The substeps of a period of ``dt`` s: as many as keep each at most `SUBSTEP`."""
    return max(1, int(np.ceil(dt / SUBSTEP - 1e-9)))


def _first_order_hold(A: Array, B: Array, h: float) -> tuple[Array, Array, Array, Array]:
    """The exact substep of the car but ``e``, for ``e`` linear in time and ``d`` held: the
    exponential of ``[[A_b, a_e, 0, b_d], [0, 0, 1, 0], 0, 0]`` over states ``[z_b, e, e', d]``."""
    body = _besides_e(A.shape[-1])
    nb = len(body)
    M = np.zeros((*A.shape[:-2], nb + 3, nb + 3))
    M[..., :nb, :nb] = A[..., body, :][..., :, body]
    M[..., :nb, nb] = A[..., body, 2]  # e's pull on the car
    M[..., :nb, nb + 2] = B[..., body, 1]  # the disturbance's
    M[..., nb, nb + 1] = 1.0  # de/dt = its slope
    E = vehicle.expm(M * h)
    return E[..., :nb, :nb], E[..., :nb, nb], E[..., :nb, nb + 1], E[..., :nb, nb + 2]


class FlatMotion(NamedTuple):
    """A `Motion` as the componentwise math reads it: each matrix flattened row by row, so
    that entry ``(i, k)`` of an ``r x c`` matrix is ``M[i * c + k]``, a number (one car, or
    every car alike) or an ``(N,)`` array (a car each); floats for the single env, arrays for a
    batch, 1-d arrays in compiled code. ``hold_inputs`` are the columns ``hold_start``,
    ``hold_slope`` and ``hold_disturbance`` side by side; ``decay`` is the lag's over a
    substep ``h`` (0 without lag), ``period_decay`` over the whole period."""

    Phi: Any
    Gamma: Any
    hold_state: Any
    hold_inputs: Any
    xi: Any
    V: Any
    rate: float | None
    kinematic: bool
    substeps: int
    h: float
    decay: Any
    period_decay: Any
    ramp: float
    """``tan(rate h)``: how far the limit turns ``e = tan(delta)`` in a substep, by the
    addition formula (0.0 without a limit)."""


def flat_motion(m: Motion, dt: float) -> FlatMotion:
    """``m`` flattened for `step` (see `FlatMotion`)."""
    h = dt / m.substeps
    lagged = m.xi > 0
    with np.errstate(divide="ignore"):  # no lag: the decay is 0 either way
        decay = np.exp(-h / np.where(lagged, m.xi, 1.0)) * lagged
        period_decay = np.exp(-dt / np.where(lagged, m.xi, 1.0)) * lagged
    inputs = np.stack([m.hold_start, m.hold_slope, m.hold_disturbance], axis=-1)
    return FlatMotion(
        None if m.Phi is None else _flat(m.Phi, m.per_car),
        None if m.Gamma is None else _flat(m.Gamma, m.per_car),
        _flat(m.hold_state, m.per_car),
        _flat(inputs, m.per_car),
        m.xi,
        m.V,
        m.rate,
        m.kinematic,
        m.substeps,
        h,
        decay,
        period_decay,
        0.0 if m.rate is None else float(np.tan(m.rate * h)),
    )


def _flat(M: Array, per_car: bool) -> Array:
    """``(r, c)`` as ``(r c,)``; per car, ``(N, r, c)`` as ``(r c, N)``."""
    return M.reshape(len(M), -1).T if per_car else M.reshape(-1)


def as_floats(fm: FlatMotion) -> FlatMotion:
    """A shared car's `FlatMotion` in Python floats: the single env's step, a few microseconds."""
    floats: dict[str, Any] = {
        name: value.tolist() if value.ndim else float(value)
        for name, value in fm._asdict().items()
        if isinstance(value, np.ndarray)
    }
    return fm._replace(**floats)


def propagate(
    z: Array, u: Array, d: Array, m: Motion, dt: float, fm: FlatMotion | None = None
) -> Array:
    """The plant states ``z`` ``(N, n)`` one period later, under the held command ``u`` and
    disturbance ``d`` ``(N,)``: `exact_period`, or `substepped` for the cars where that is
    needed (the kinematic model; a rate limit that `binds`). ``fm``: ``flat_motion(m, dt)``,
    where the caller keeps it."""
    fm = flat_motion(m, dt) if fm is None else fm
    columns = steered(tuple(z[:, i] for i in range(z.shape[1])), u, fm.xi)
    if fm.Phi is None:
        return _stacked(substepped(fm, columns, u, d))
    exact = _stacked(exact_period(fm, columns, u, d))
    if fm.rate is None:
        return exact
    rows = np.flatnonzero(binds(fm, columns[2], u))
    if len(rows):
        few = flat_motion(m.rows(rows), dt)
        exact[rows] = _stacked(substepped(few, tuple(c[rows] for c in columns), u[rows], d[rows]))
    return exact


def one_period(fm: FlatMotion, z: tuple[Any, ...], u: Any, d: Any) -> tuple[Any, ...]:
    """`propagate` for one car: its components ``z`` one period later (floats, or compiled
    code, where a branch on the car is cheap)."""
    z = steered(z, u, fm.xi)
    if fm.Phi is None or (fm.rate is not None and binds(fm, z[2], u)):
        return substepped(fm, z, u, d)
    return exact_period(fm, z, u, d)


def either_period(fm: FlatMotion, z: tuple[Any, ...], u: Any, d: Any, substeps: int) -> Any:
    """`one_period` without a branch on the car: the ``substeps`` substeps (``fm.substeps``) and
    the exact period both, and the one `binds` picks (the same numbers). Compiled code's vector
    loops run it with the loop written out (`lanekeep_env.compiled.vector_period_rule`)."""
    z = steered(z, u, fm.xi)
    moved = z
    for _ in range(substeps):
        moved = substep(fm, moved, u, d)
    return picked(binds(fm, z[2], u), moved, exact_period(fm, z, u, d))


def picked(flag: Any, a: tuple[Any, ...], b: tuple[Any, ...]) -> tuple[Any, ...]:
    """``a`` where ``flag``, else ``b``, component by component (compiled code writes it out)."""
    return tuple(ops.select(flag, x, y) for x, y in zip(a, b, strict=True))


def _stacked(columns: tuple[Any, ...]) -> Array:
    return np.stack(np.broadcast_arrays(*columns), axis=1)


def steered(z: tuple[Any, ...], u: Any, xi: Any) -> tuple[Any, ...]:
    """``z`` with the steering ``e`` (index 2) set to the command where there is no lag."""
    return z[:2] + (ops.select(xi == 0, u, z[2]),) + z[3:]  # noqa: RUF005 (see `substep`)


def exact_period(fm: FlatMotion, z: tuple[Any, ...], u: Any, d: Any) -> tuple[Any, ...]:
    """``Phi z + Gamma [u, d]``: one period of a linear car, exactly."""
    return affine(fm.Phi, z, fm.Gamma, (u, d))


def binds(fm: FlatMotion, e: Any, u: Any) -> Any:
    """Whether the rate limit can bind in the period: the lag's rate ``|u - e|/xi`` is largest
    at its start, and the limit ``rate (1 + e^2)`` smallest at the smallest ``|e|`` passed."""
    end = u + (e - u) * fm.period_decay
    smallest = ops.select(e * end < 0.0, 0.0, ops.minimum(e * e, end * end))
    return ops.absolute(u - e) > fm.xi * fm.rate * (1.0 + smallest)


def substepped(fm: FlatMotion, z: tuple[Any, ...], u: Any, d: Any) -> tuple[Any, ...]:
    """One period in `FlatMotion.substeps` substeps (see the module docstring)."""
    for _ in range(fm.substeps):
        z = substep(fm, z, u, d)
    return z


def substep(fm: FlatMotion, z: tuple[Any, ...], u: Any, d: Any) -> tuple[Any, ...]:
    """One substep: ``e`` as the slower of the lag and the rate limit, the rest of the car
    exactly for ``e`` linear between the substep's ends."""
    e = z[2]
    e_next = _steering_after(fm, e, u)
    body = z[:2] + z[3:]
    slope = (e_next - e) / fm.h
    moved = _bent(fm, body, affine(fm.hold_state, body, fm.hold_inputs, (e, slope, d)))
    # Concatenated, not starred: numba compiles `a + (x,) + b` and fails on `(*a, x, *b)`.
    return moved[:2] + (e_next,) + moved[2:]  # noqa: RUF005


def _steering_after(fm: FlatMotion, e: Any, u: Any) -> Any:
    """``e`` a substep later: the slower of the lag and the rate limit. (Each variant returns:
    a variable set in a branch, inlined ten times, upset numba's IR checks.)"""
    lagged = u + (e - u) * fm.decay
    if fm.rate is None:
        return lagged
    turn = ops.sign(u - e) * fm.ramp  # tan(+-rate h): the motor turns the wheels at most rate h
    ramp = (e + turn) / (1.0 - e * turn)  # tan(atan(e) +- rate h)
    return ops.select(ops.absolute(ramp - e) < ops.absolute(lagged - e), ramp, lagged)


def _bent(fm: FlatMotion, body: tuple[Any, ...], moved: tuple[Any, ...]) -> tuple[Any, ...]:
    """``moved`` as model (1) moves: ``V sin(psi)`` where model (3) has ``V psi``."""
    if not fm.kinematic:
        return moved
    bend = ops.sin(body[1]) - body[1] + ops.sin(moved[1]) - moved[1]
    return (moved[0] + fm.V * fm.h / 2.0 * bend,) + moved[1:]  # noqa: RUF005


def _besides_e(n: int) -> list[int]:
    """The state indices of the car but its steering ``e`` (index 2)."""
    return [i for i in range(n) if i != 2]
