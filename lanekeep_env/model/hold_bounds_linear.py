"""Bounds along one hold of a lagged linear car, for the every-instant filter of
`lanekeep_env.model.linear_every_instant`: the largest size of a quadratic over the box of held
commands and disturbances (`largest_on_box`), a bound on ``|e^(M tau)|`` over the hold
(`growth`), the diagonal scaling under which the norms those bounds read are least
(`balancing`), and with them a bound on a quadratic barrier's third derivative along the hold
(`third_bound`, `third_derivative_bound`)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lanekeep_env.core.linalg import expm
from lanekeep_env.model.linear import Matrix

Array = NDArray[np.float64]
GROWTH_GRID = 512
"""The points of the hold at which `growth` evaluates `|e^(M tau)|`."""


def growth(M: Matrix, dt: float) -> float:
    """An upper bound on ``|e^(M tau)|`` (2-norm) over ``tau`` in ``[0, dt]``: the largest at
    ``GROWTH_GRID + 1`` evenly spaced points, times ``e^(|M| sigma)`` for their spacing
    ``sigma`` (``e^(M tau) = e^(M tau_i) e^(M (tau - tau_i))``, and the second factor is at
    most that)."""
    times = dt * np.arange(GROWTH_GRID + 1) / GROWTH_GRID
    exponentials = expm(M[None] * times[:, None, None])
    largest = float(np.max(np.linalg.norm(exponentials, ord=2, axis=(1, 2))))
    return largest * math.exp(norm(M, 2) * dt / GROWTH_GRID)


class ThirdBound(NamedTuple):
    """What `T` reads, in coordinates ``z = scale * z_hat``: ``M`` there, ``|M^2|``, ``G``,
    ``|N| u_max + |E| D``, and each barrier's ``(|sym(H M)|, |H|, |g|)``."""

    scale: Array
    M: Array
    M2_norm: float
    growth: float
    drive: float
    forms: tuple[tuple[float, float, float], ...]


def third_bound(
    M: Matrix,
    drives: tuple[tuple[Matrix, float], ...],
    dt: float,
    barriers: tuple[tuple[Matrix, Matrix], ...],
) -> ThirdBound:
    """`ThirdBound` of the car ``dz/dt = M z + sum_i N_i v_i`` with each ``|v_i| <= V_i``
    (``drives``: the pairs ``(N_i, V_i)``) over a hold of ``dt``, for the barriers ``(H, g)``,
    in the balanced coordinates ``z = S z_hat`` (`balancing`)."""
    scale = balancing(M)
    M_hat = M * scale[None, :] / scale[:, None]
    drive = 0.0
    for column, size in drives:
        drive += norm(column / scale) * size
    forms = []
    for H, g in barriers:
        H_hat = H * np.outer(scale, scale)
        mixed = H_hat @ M_hat
        forms.append((norm(mixed + mixed.T, 2) / 2.0, norm(H_hat, 2), norm(g * scale)))
    spread = (M_hat, norm(M_hat @ M_hat, 2), growth(M_hat, dt), drive)
    return ThirdBound(scale, *spread, tuple(forms))


def third_derivative_bound(t: ThirdBound, index: int, z: Array, dt: float) -> Array:
    """``T >= |B'''|`` over the hold for the barrier ``index`` of ``t`` at a batch of
    states ``z`` (one a row): ``B''' = 6 z'^T H M z' + (2 H z + g)^T M^2 z'``, with
    ``|z'| <= G W``, ``W = |M z| + sum_i |N_i| V_i`` and ``|z| <= |z_k| + dt G W``, in the
    balanced coordinates, where these norms are far smaller."""
    mixed, H_norm, g_norm = t.forms[index]
    scaled = z / t.scale
    speed = t.growth * (np.linalg.norm(scaled @ t.M.T, axis=1) + t.drive)
    radius = np.linalg.norm(scaled, axis=1) + dt * speed
    return 6.0 * mixed * speed**2 + (2.0 * H_norm * radius + g_norm) * t.M2_norm * speed


def balancing(M: Matrix, sweeps: int = 50) -> Array:
    """A diagonal scaling ``s`` for which ``diag(s)^-1 M diag(s)`` has each row's
    off-diagonal norm equal to its column's (Osborne's iteration): the norms of the scaled
    matrix, and so the margins' bounds, are then near their least (the tyre model's ``|M|``
    falls from 121 to 23 at Table I and 20 m/s)."""
    scale, A = np.ones(len(M)), np.array(M, dtype=float)
    for _ in range(sweeps):
        for i in range(len(A)):
            column = float(np.linalg.norm(np.delete(A[:, i], i)))
            row = float(np.linalg.norm(np.delete(A[i, :], i)))
            if column > 0.0 and row > 0.0:
                factor = math.sqrt(row / column)
                scale[i] *= factor
                A[:, i] *= factor
                A[i, :] /= factor
    return scale


def largest_on_box(Q: Array, l: Array, c: Array, u_max: float, D: float) -> Array:
    """``max |v^T Q v + l . v + c|`` over ``|v_0| <= u_max``, ``|v_1| <= D`` for ``Q`` ``(K, 2,
    2)`` symmetric, ``l`` ``(N, K, 2)`` and ``c`` ``(N, K)``: the extremes of a quadratic on a
    box lie at its corners or at a stationary point of an edge or of its inside, each of which
    is among the candidates (clipped into the box where it falls outside, which adds a point
    of the box and loses none)."""
    box = np.array([u_max, D])
    candidates = [
        np.broadcast_to(np.array([su * u_max, sd * D]), l.shape) for su in (-1, 1) for sd in (-1, 1)
    ]
    for free_axis in (0, 1):
        fixed = 1 - free_axis
        for end in (-box[fixed], box[fixed]):
            curvature = Q[:, free_axis, free_axis]
            pull = l[..., free_axis] + 2.0 * Q[:, free_axis, fixed] * end
            with np.errstate(divide="ignore", invalid="ignore"):
                stationary = np.where(curvature != 0.0, -pull / (2.0 * curvature), 0.0)
            point = np.empty_like(l)
            point[..., free_axis] = np.clip(stationary, -box[free_axis], box[free_axis])
            point[..., fixed] = end
            candidates.append(point)
    determinant = Q[:, 0, 0] * Q[:, 1, 1] - Q[:, 0, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        inside = np.stack(
            [
                (-l[..., 0] * Q[:, 1, 1] + l[..., 1] * Q[:, 0, 1]) / (2.0 * determinant),
                (-l[..., 1] * Q[:, 0, 0] + l[..., 0] * Q[:, 0, 1]) / (2.0 * determinant),
            ],
            axis=-1,
        )
    inside = np.where(np.isfinite(inside), inside, 0.0)
    candidates.append(np.clip(inside, -box, box))
    # Written out for the 2 x 2 form: einsum over axes of size 2 costs most of the filter.
    q00, q01, q11 = Q[:, 0, 0], Q[:, 0, 1] + Q[:, 1, 0], Q[:, 1, 1]
    largest = np.zeros(c.shape)
    for v in candidates:
        u, d = v[..., 0], v[..., 1]
        value = q00 * u * u + q01 * u * d + q11 * d * d + l[..., 0] * u + l[..., 1] * d + c
        largest = np.maximum(largest, np.abs(value))
    return largest


def norm(x: ArrayLike, order: Any = None) -> float:
    """``np.linalg.norm`` as a float."""
    return float(np.linalg.norm(np.asarray(x, dtype=float), ord=order))
