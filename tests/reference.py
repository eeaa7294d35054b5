"""Independent reference derivations that the tests compare the package against."""

from __future__ import annotations

import numpy as np

from lanekeep_env.core.params import Params


def lagged_vector_field(
    state: np.ndarray, u: float, p: Params, model: str = "linear"
) -> np.ndarray:
    """The right-hand side of (3), or of (1) with the lag, written out independently."""
    _, psi, e = state
    dy = p.V * (np.sin(psi) if model == "kinematic" else psi)
    return np.array([dy, p.V * e / p.l, (u - e) / p.xi])


def rk4(
    state: np.ndarray, u: float, p: Params, dt: float, substeps: int, model: str = "linear"
) -> np.ndarray:
    """Classic RK4 with ``substeps`` steps over ``dt``: the fine-step reference integration."""
    x = np.array(state, dtype=float)
    h = dt / substeps
    for _ in range(substeps):
        k1 = lagged_vector_field(x, u, p, model)
        k2 = lagged_vector_field(x + h / 2 * k1, u, p, model)
        k3 = lagged_vector_field(x + h / 2 * k2, u, p, model)
        k4 = lagged_vector_field(x + h * k3, u, p, model)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def box_corners(state: np.ndarray, p: Params) -> np.ndarray:
    """Lateral offsets of the four bounding-box corners, by explicit rotation of each corner."""
    y, psi, _ = state
    corners = [(s, q) for s in (p.l + p.l_f, -p.l_r) for q in (p.w / 2, -p.w / 2)]
    return np.array([y + s * np.sin(psi) + q * np.cos(psi) for s, q in corners])


def command_pattern(
    pattern: str, n: int, dt: float, steps: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """``steps`` nominal commands for ``n`` cars beyond a steering limit of 1: full lock either
    way (``"lock"``), bang-bang every 0.3 s (``"bang-bang"``), or uniform random."""
    sign = rng.choice([-1.0, 1.0], size=n)
    if pattern == "lock":
        return [sign * 1.5] * steps
    if pattern == "bang-bang":
        return [sign * 1.5 * (-1.0) ** (k * dt // 0.3) for k in range(steps)]
    return [rng.uniform(-1.5, 1.5, n) for _ in range(steps)]
