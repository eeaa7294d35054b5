"""One control period of a plant-option car under a zero-order hold of ``u`` and ``d``.

* **Exact** where the car is linear: model (3) and the dynamic model, with a disturbance, are
  linear time-invariant, so one period is ``z+ = Phi z + Gamma [u, d]`` from a matrix
  exponential (`lanekeep_env.model.vehicle.discretise`), whatever the lag or the tyres.
* **In substeps** of at most `SUBSTEP` for a car whose steering-rate limit binds in the
  period, and for the kinematic model (1). In each substep of length ``h``:

  - the steering ``e`` moves exactly as the slower of the lag, ``e -> u + (e - u) exp(-h/xi)``,
    and the rate limit, ``delta -> delta +- steer_rate_max h`` with ``e = tan(delta)``;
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
    substeps = max(1, int(np.ceil(dt / SUBSTEP - 1e-9)))
    hold = _first_order_hold(A, B, dt / substeps)
    xi, V = np.asarray(car.xi, dtype=np.float64), np.asarray(car.V, dtype=np.float64)
    return Motion(
        Phi, Gamma, *hold, xi, V, plant.steer_rate_max, kinematic, substeps, per_car=A.ndim == 3
    )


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


def propagate(z: Array, u: Array, d: Array, m: Motion, dt: float) -> Array:
    """The plant states ``z`` ``(N, n)`` one period later, under the held command ``u`` and
    disturbance ``d`` ``(N,)``. Without lag the steering takes the command at once."""
    z = z.copy()
    z[:, 2] = np.where(m.xi == 0, u, z[:, 2])
    if m.Phi is None or m.Gamma is None:
        return _substeps(z, u, d, m, dt)
    exact = _matvec(m.Phi, z) + _matvec(m.Gamma, np.stack([u, d], axis=-1))
    if m.rate is None:
        return exact
    rows = np.flatnonzero(_binds(z[:, 2], u, m, dt))
    if len(rows):
        exact[rows] = _substeps(z[rows], u[rows], d[rows], m.rows(rows), dt)
    return exact


def _binds(e: Array, u: Array, m: Motion, dt: float) -> NDArray[np.bool_]:
    """Whether the rate limit can bind in the period: the lag's rate ``|u - e|/xi`` is largest
    at its start, and the limit ``rate (1 + e^2)`` smallest at the smallest ``|e|`` passed."""
    assert m.rate is not None
    end = u + (e - u) * np.exp(-dt / m.xi)
    smallest = np.where(e * end < 0.0, 0.0, np.minimum(e * e, end * end))
    return np.abs(u - e) > m.xi * m.rate * (1.0 + smallest)


def _substeps(z: Array, u: Array, d: Array, m: Motion, dt: float) -> Array:
    h = dt / m.substeps
    decay = np.exp(-h / np.where(m.xi > 0, m.xi, 1.0)) * (m.xi > 0)
    body = _besides_e(z.shape[1])
    for _ in range(m.substeps):
        e = z[:, 2]
        e_next = u + (e - u) * decay
        if m.rate is not None:  # the motor turns the wheels at most rate h in the substep
            ramp = np.tan(np.arctan(e) + np.sign(u - e) * m.rate * h)
            e_next = np.where(np.abs(ramp - e) < np.abs(e_next - e), ramp, e_next)
        rest = z[:, body]
        slope = (e_next - e) / h
        moved = (
            _matvec(m.hold_state, rest)
            + _scaled(m.hold_start, e)
            + _scaled(m.hold_slope, slope)
            + _scaled(m.hold_disturbance, d)
        )
        if m.kinematic:  # model (1): V sin(psi) where (3) has V psi
            bend = np.sin(rest[:, 1]) - rest[:, 1] + np.sin(moved[:, 1]) - moved[:, 1]
            moved[:, 0] += m.V * h / 2.0 * bend
        z = np.insert(moved, 2, e_next, axis=1)
    return z


def _besides_e(n: int) -> list[int]:
    """The state indices of the car but its steering ``e`` (index 2)."""
    return [i for i in range(n) if i != 2]


def _scaled(column: Array, x: Array) -> Array:
    return column * x[:, None]


def _matvec(M: Array, z: Array) -> Array:
    return z @ M.T if M.ndim == 2 else (M @ z[:, :, None])[:, :, 0]
