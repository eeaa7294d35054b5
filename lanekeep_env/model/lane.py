"""The lane-keeping task: bounding-box geometry, the reward, and the initial-state sets.

All functions are pure and take a state ``(3,)`` or a batch ``(N, 3)``.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import ahead, ops
from lanekeep_env.core.generators import Generators
from lanekeep_env.core.ops import Components, Flag, Scalar, State, unstack
from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, tyre_lane
from lanekeep_env.model.vehicle import Tyres

Array = NDArray[np.float64]

STEER_WEIGHT = 0.1
"""Weight of ``(e / u_max)^2`` in the reward, with ``e = tan(delta)``."""
RATE_WEIGHT = 0.01
"""Weight of ``(de/dt)^2``, the steering rate in 1/s, in the reward."""

INIT_SETS = ("box", "cbf", "lccbf", "bscbf", "hocbf")
"""Initial-state sets: a small box in the lane, S, S_lc ∩ S~, S_bs and S ∩ S_ho. On the dynamic
car (``tyres`` given), ``"lccbf"`` is the tyre-model filter's S_lc ∩ S~
(`lanekeep_env.model.tyre_lane.in_lccbf_set`), on the slice where an episode starts: the
chassis in steady cornering at ``e``."""
BOX_HALF_WIDTHS = np.array([0.5, 0.05, 0.05])
"""Half-widths of the ``"box"`` set in ``(y_R [m], psi [rad], e [1])``."""


def lane_margin(state: State, p: Params) -> Scalar:
    """Distance (m) from the corner nearest to a boundary to that boundary; negative when out.

    Exact geometry: the box reaches ``l + l_f`` ahead of R and ``l_r`` behind it, is ``w`` wide
    and is rotated by psi, so its corners lie at ``y_R + s sin(psi) +- (w/2) cos(psi)`` for
    ``s`` in ``{l + l_f, -l_r}`` (see `Params.box_extent`).
    """
    y, psi, _ = unstack(state)
    offset, half_length, half_width = p.box_extent
    sin_psi = ops.sin(psi)
    abs_cos_psi = ops.sqrt(1.0 - sin_psi * sin_psi)  # cheaper than a second trigonometric call
    extent = half_length * ops.absolute(sin_psi) + half_width * abs_cos_psi
    return p.y_max - ops.absolute(y + offset * sin_psi) - extent


def reward_terms(
    state: State, next_state: State, p: Params, dt: float, u_max: float
) -> tuple[Scalar, Scalar, Scalar]:
    """The three penalties of the reward ``1 - center - steer - rate`` over one period.

    ``center = (y_R / y_max)^2`` at the new state, ``steer = STEER_WEIGHT (e / u_max)^2`` and
    ``rate = RATE_WEIGHT (de/dt)^2`` with the mean rate over the period in 1/s, where
    ``e = tan(delta)`` is the actual steering: within 1% of delta itself below 10 degrees.
    """
    e_before = unstack(state)[2]
    y, _, e = unstack(next_state)
    offset, steering, rate = y / p.y_max, e / u_max, (e - e_before) / dt
    return offset * offset, STEER_WEIGHT * steering * steering, RATE_WEIGHT * rate * rate


class Transition(NamedTuple):
    """One control period of the task: what the env returns, for one car or a batch."""

    state: tuple[Scalar, Scalar, Scalar]  # (y_R, psi, e) after the period
    u: Scalar  # the command applied, inside the steering limit
    clipped: Scalar
    reward: Scalar
    reward_center: Scalar
    reward_steer: Scalar
    reward_rate: Scalar
    h: Scalar  # the lane CBF (13) after the period
    margin: Scalar  # see lane_margin; negative when out of the lane


def transition(
    state: State, command: Scalar, p: Params, dt: float, model: str, u_max: float
) -> Transition:
    """Saturate the command, hold it for ``dt``, and score the new state."""
    state = unstack(state)
    u = ops.clip(command, -u_max, u_max)
    return score(state, dynamics.propagate(state, u, p, dt, model), u, command, p, dt, u_max)


def score(
    state: Components,
    after: Components,
    u: Scalar,
    command: Scalar,
    p: Any,
    dt: float,
    u_max: float,
    h: Scalar | None = None,
    margin: Scalar | None = None,
) -> Transition:
    """The `Transition` from ``state`` to ``after`` under the saturated ``command``,
    ``u``: reward, lane CBF and margin for the car ``p`` (a `Params`, or a
    `ParamsRecord` of per-car arrays). ``h`` and ``margin``
    replace the straight lane's where the caller measures them otherwise (a curved road)."""
    center, steer, rate = reward_terms(state, after, p, dt, u_max)
    return _transition_of(
        after,
        u,
        u != command,
        1.0 - center - steer - rate,
        center,
        steer,
        rate,
        barriers.lane_cbf(after, p) if h is None else h,
        lane_margin(after, p) if margin is None else margin,
    )


def _transition_of(*fields: Any) -> Transition:
    """``Transition(*fields)``, built by ``tuple.__new__``: the namedtuple's own ``__new__`` is
    Python code, which cost a quarter of a single env's step."""
    return tuple.__new__(Transition, fields)


def in_init_set(init_set: str, states: State, p: Params) -> Flag:
    """Whether each state lies in the named initial-state set (see `INIT_SETS`)."""
    states = unstack(states)
    if init_set == "box":
        return _in_box(states) & (lane_margin(states, p) >= 0.0)
    lane_safe = barriers.lane_cbf(states, p) >= 0.0
    if init_set == "cbf":
        return lane_safe
    if init_set == "lccbf":
        return lane_safe & (barriers.lccbf_value(states, p) >= 0.0)
    if init_set == "bscbf":
        return barriers.bscbf_value(states, p) >= 0.0
    if init_set == "hocbf":
        return lane_safe & (barriers.hocbf_value(states, p) >= 0.0)
    raise ValueError(f"init_set={init_set!r}: must be one of {INIT_SETS}")


def _in_box(states: Components) -> Flag:
    """Whether each state lies in the box of `BOX_HALF_WIDTHS` (not yet cut to the lane)."""
    y, psi, e = states
    hy, hpsi, he = BOX_HALF_WIDTHS.tolist()
    return (ops.absolute(y) <= hy) & (ops.absolute(psi) <= hpsi) & (ops.absolute(e) <= he)


def _own_tyre_set(init_set: str, tyres: Tyres | None) -> Tyres | None:
    """``tyres`` where the set is a tyre filter's own (`INIT_SETS`; tested as arrays, in five
    states), else None."""
    return tyres if init_set in tyre_lane.TYRE_BARRIERS else None


def _sampling_box(init_set: str, p: Params, u_max: float, tyres: Tyres | None) -> Array:
    """Half-widths of a box that holds the set: the ellipse h >= 0, and ``|e| <= u_max``."""
    own = _own_tyre_set(init_set, tyres)
    if own is not None:
        return tyre_lane.sampling_box(p, own, u_max)
    if init_set == "box":
        return np.minimum(BOX_HALF_WIDTHS, [np.inf, np.inf, u_max])
    extents = lane_extents(p)
    return np.array([extents[0], extents[1], u_max])


def lane_ellipse(p: Params) -> tuple[Array, float]:
    """`(M, d)` with `h = d - x'M x` of (13), `x = (y_R, psi)`: `h >= 0` is the ellipse
    `x'M x <= d` (`M` positive definite)."""
    a, b, c, d = p.lane_cbf_coefficients
    return -np.array([[c, b / 2.0], [b / 2.0, a]]), d


def lane_extents(p: Params) -> Array:
    """`(max |y_R|, max |psi|)` over the ellipse `h >= 0`: `sqrt(d diag(M^-1))`."""
    M, d = lane_ellipse(p)
    return np.sqrt(d * np.diag(np.linalg.inv(M)))


SET_NAMES = {
    "box": "the box",
    "cbf": "S",
    "lccbf": "S_lc ∩ S~",
    "bscbf": "S_bs",
    "hocbf": "S ∩ S_ho",
}
PROBE_DRAWS = 4096
"""States drawn around a set by `check_init_set`: a set that none of them hits is empty or
a sliver, and drawing from it would take millions of tries."""
MAX_DRAWS = 1_000_000
"""Candidates `sample_initial_states` draws for each state it is asked for, at most."""
RESET_CHUNK = 16
"""Candidates a reset draws at a time: at least one lies in every set at Table I's parameters
most of the time, and 16 cost hardly more to draw than one."""


def _empty(init_set: str, draws: int) -> ValueError:
    return ValueError(
        f"init_set={init_set!r}: none of {draws:,} states drawn around {SET_NAMES[init_set]} lies"
        " in it: the set is empty or tiny for these parameters (a lane barely wider than the"
        " car, a tiny steering limit, or a large lag or speed)"
    )


def check_init_set(init_set: str, p: Params, u_max: float, tyres: Tyres | None = None) -> None:
    """A ValueError unless some of `PROBE_DRAWS` seeded draws lie in the set (of the dynamic
    car with ``tyres``, see `INIT_SETS`)."""
    candidates = np.random.default_rng(0).uniform(-1.0, 1.0, (PROBE_DRAWS, 3))
    candidates *= _sampling_box(init_set, p, u_max, tyres)
    if not np.any(_accepted(init_set, candidates, p, u_max, tyres)):
        raise _empty(init_set, PROBE_DRAWS)


def _accepted(
    init_set: str, candidates: Array, p: Params, u_max: float, tyres: Tyres | None
) -> NDArray[np.bool_]:
    """Which candidates ``(N, 3)`` lie in the set cut to ``|e| <= u_max``."""
    within = np.abs(candidates[:, 2]) <= u_max
    own = _own_tyre_set(init_set, tyres)
    if own is not None:
        return tyre_lane.in_own_set(init_set, candidates, p, own, u_max) & within
    return np.asarray(in_init_set(init_set, candidates, p)) & within


def sample_initial_states(
    init_set: str,
    n: int,
    rng: np.random.Generator,
    p: Params,
    u_max: float,
    tyres: Tyres | None = None,
) -> Array:
    """``n`` states drawn uniformly from the named set by rejection from a bounding box.

    Every set is cut to ``|e| <= u_max``: a lagged command never exceeds the steering limit. A
    ValueError says so when `MAX_DRAWS` candidates a state find none. ``tyres``: the dynamic
    car's, whose ``"lccbf"`` and ``"bscbf"`` sets are its own filters' (`INIT_SETS`), tested
    as arrays.
    """
    half_widths = _sampling_box(init_set, p, u_max, tyres)
    one_by_one = n == 1 and _own_tyre_set(init_set, tyres) is None
    if one_by_one:  # a reset: test candidates one by one as floats, far cheaper than as arrays
        for _ in range(MAX_DRAWS // RESET_CHUNK):
            candidates = rng.uniform(-1.0, 1.0, size=(RESET_CHUNK, 3)) * half_widths
            for candidate in candidates.tolist():
                if abs(candidate[2]) <= u_max and in_init_set(init_set, tuple(candidate), p):
                    return np.array([candidate])
        raise _empty(init_set, MAX_DRAWS)
    if ahead.can_draw_ahead(rng):  # the loop below, bit for bit, in a few large draws
        return ahead.draw_ahead(
            rng,
            n,
            half_widths,
            lambda found: 4 * (n - found) + 8,
            lambda candidates: _accepted(init_set, candidates, p, u_max, tyres),
            lambda drawn: _empty(init_set, drawn) if drawn > MAX_DRAWS * n else None,
        )
    accepted: list[Array] = []
    found = drawn = 0
    while found < n:
        if drawn > MAX_DRAWS * n:
            raise _empty(init_set, drawn)
        batch = rng.uniform(-1.0, 1.0, size=(4 * (n - found) + 8, 3)) * half_widths
        drawn += len(batch)
        batch = batch[_accepted(init_set, batch, p, u_max, tyres)]
        accepted.append(batch)
        found += len(batch)
    return np.concatenate(accepted)[:n]


def one_state_each(
    init_set: str,
    generators: Generators,
    rows: NDArray[np.intp],
    p: Params,
    u_max: float | Array,
) -> Array:
    """A state ``(len(rows), 3)`` for each generator ``rows`` picks, bit for bit the one that
    ``sample_initial_states(init_set, 1, rng, p, u_max)`` draws with it (a reset of model
    (3)), and each generator left where that leaves it. The candidates of every generator
    are tested at once: a vector env's autoreset costs a draw per car and no Python test.
    ``u_max``: one steering limit, or one per row."""
    limits = np.broadcast_to(np.asarray(u_max, dtype=np.float64), (len(rows),))
    half_widths = np.tile(_sampling_box(init_set, p, np.inf, None), (len(rows), 1))
    half_widths[:, 2] = np.minimum(half_widths[:, 2], limits)  # as the box of each limit
    states = np.empty((len(rows), 3))
    pending = np.arange(len(rows))
    for _ in range(MAX_DRAWS // RESET_CHUNK):
        if not len(pending):
            return states
        # uniform(-1, 1) is -1 + 2 U of random()'s U, bit for bit
        draws = generators.random(rows[pending], 3 * RESET_CHUNK).reshape(-1, RESET_CHUNK, 3)
        candidates = (-1.0 + 2.0 * draws) * half_widths[pending, None, :]
        inside = _inside(
            init_set, candidates.reshape(-1, 3), p, np.repeat(limits[pending], RESET_CHUNK)
        ).reshape(len(pending), RESET_CHUNK)
        found = inside.any(axis=1)
        first = inside.argmax(axis=1)  # the first candidate in the set, as the loop takes it
        states[pending[found]] = candidates[found, first[found]]
        pending = pending[~found]
    if len(pending):
        raise _empty(init_set, MAX_DRAWS)
    return states


def _inside(init_set: str, candidates: Array, p: Params, limits: Array) -> NDArray[np.bool_]:
    """`in_init_set` of each candidate as arrays, cut to ``|e| <= limits``; for the box,
    decided as floats (as a single reset decides) where the array's sine could differ in the
    last bit: the corners within 1e-9 m of the lane's boundary."""
    within = np.abs(candidates[:, 2]) <= limits
    if init_set != "box":
        return within & in_init_set(init_set, candidates, p)
    margin = lane_margin(candidates, p)
    inside = within & _in_box(unstack(candidates)) & (margin >= 0.0)
    for i in np.flatnonzero(np.abs(margin) <= 1e-9).tolist():
        state = tuple(candidates[i].tolist())
        inside[i] = bool(within[i]) and bool(in_init_set(init_set, state, p))
    return inside
