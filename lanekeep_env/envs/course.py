"""What the single and vector envs do with their ``road=`` argument, in one place.

A `Course` holds the road's specification (a fixed `Road` or
`RandomRoads`), its curvature bound, the lane narrowed for it (the
filters' lane, in which the initial-state sets are drawn), and the curvature preview the
observation carries.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env import road
from lanekeep_env.core import checks, ops
from lanekeep_env.core.generators import Generators
from lanekeep_env.core.ops import Scalar
from lanekeep_env.core.params import Params
from lanekeep_env.model import curved, lane, tyre_lane
from lanekeep_env.model.vehicle import Tyres
from lanekeep_env.plant import Plant
from lanekeep_env.plant.fleet import Fleet
from lanekeep_env.road import named as roads
from lanekeep_env.road.centerline import Road

Array = NDArray[np.float64]
ROAD_PREVIEW = (10.0, 20.0, 40.0)
"""The preview distances (m) of ``LaneKeepLagRoad-v0``'s observation."""
MAX_PREVIEW = 1000.0


class Course:
    """The road of an env with parameters ``p``, steering limit ``u_max`` and episodes of
    ``time_limit`` s. ``preview=None`` keeps the observation ``[y_R, psi, e]``. ``tyres``:
    the dynamic car's (None for model (3)), for its initial-state sets."""

    def __init__(
        self,
        spec: object,
        p: Params,
        u_max: float,
        time_limit: float,
        preview: Sequence[float] | None,
        tyres: Tyres | None = None,
    ) -> None:
        self.spec = roads.road_spec(spec)
        self.kappa_max = roads.spec_max_curvature(self.spec)
        self.slope_max = roads.spec_max_slope(self.spec)
        road.check_road(self.kappa_max, p, u_max, self.slope_max)
        self.narrowed = road.lane_within(p, self.kappa_max)
        self.curved = not (isinstance(self.spec, Road) and self.spec.is_straight)
        self.preview = _preview(preview)
        self.p, self.u_max = p, u_max
        self.tyres = tyres
        """The dynamic car's tyres, whose init set ``"lccbf"`` is its own (`lane.INIT_SETS`)."""
        # The farthest the car drives in an episode (ds/dt <= V / (1 - kappa y_max)), and what
        # its corners and its preview see beyond.
        self.travel = p.V * time_limit / (1.0 - self.kappa_max * p.y_max)
        """The farthest the car drives in an episode, m."""
        self.length = self.travel + max(self.preview or (0.0,)) + 2.0 * (p.l + p.l_f)
        compiled = _compiled() if self.curved else None
        self.margin = compiled.road_margin if compiled else curved.road_margin
        """One car's `lanekeep_env.model.curved.road_margin`, compiled where numba is."""
        self.batch_margin = compiled.batch_road_margin if compiled else curved.road_margin
        """`lanekeep_env.model.curved.road_margin` for a batch, compiled where numba is."""
        self.batch_offset = compiled.batch_hold_offset if compiled else road.hold_offset
        """`lanekeep_env.road.hold_offset` for a batch, compiled where numba is."""
        self.batch_curvature = compiled.batch_curvature if compiled else road.curvature
        """`lanekeep_env.road.curvature` for a batch, compiled where numba is."""

    def transition(
        self,
        state: Any,
        s: Scalar,
        command: Scalar,
        p: Params,
        dt: float,
        model: str,
        u_max: float,
        rd: Road,
        batch: bool = False,
    ) -> tuple[lane.Transition, Scalar]:
        """One control period of the filters' car on this road, and the new ``s``: the
        straight lane's `transition`, or on a curved road
        `transition` (``batch``: many cars at once). The single
        and the vector env both step through here."""
        if not self.curved:
            return lane.transition(state, command, p, dt, model, u_max), s
        margin, offset = (self.batch_margin, self.batch_offset) if batch else (self.margin, None)
        return curved.transition(
            state, s, command, p, dt, model, u_max, rd, self.narrowed, margin, offset
        )

    def draw(self, rng: np.random.Generator) -> Road:
        """The road of an episode: the fixed one, or a fresh random one drawn with ``rng``."""
        if isinstance(self.spec, Road):
            return self.spec
        return self.spec.draw(rng, self.length)

    def draw_each(self, rngs: Sequence[np.random.Generator]) -> Road:
        """The roads of episodes each drawn with its own generator of ``rngs``, as `draw` draws
        them, in one batch road (one road for all where it is fixed)."""
        if isinstance(self.spec, Road):
            return self.spec
        drawn = [self.spec.curvatures(rng, self.length) for rng in rngs]
        return Road(drawn[0][0], np.array([kappa for _, kappa in drawn]), "random")

    def initial_states(
        self, init_set: str, n: int, rng: np.random.Generator, rd: Road, margin: float = 0.0
    ) -> Array:
        """States drawn from ``init_set`` in the filters' coordinates ``(y_R, psi, e - l kappa)``
        of the narrowed lane (narrowed by ``margin`` m more on each side: the set of a filter
        with that margin), returned as ``(y_R, psi, e)`` at ``s = 0``."""
        lane_p = self.within(margin)
        if not self.curved:
            return lane.sample_initial_states(init_set, n, rng, lane_p, self.u_max, self.tyres)
        ahead, room = self._steering_at_start(rd, 0.0)
        states = lane.sample_initial_states(init_set, n, rng, lane_p, float(room))
        states[:, 2] += ahead
        return states

    def _steering_at_start(self, rd: Road, start: Scalar) -> tuple[Scalar, Scalar]:
        """The steering ``l kappa`` the road asks for at ``s = start`` (``start`` a float, or
        zeros for each car of a batch road), and the room it leaves below ``u_max``."""
        ahead = self.p.l * road.curvature(rd, start)
        return ahead, self.u_max - ops.absolute(ahead)

    def initial_state_each(
        self, init_set: str, generators: Generators, rows: NDArray[np.intp], rd: Road
    ) -> Array | None:
        """A state for each generator ``rows`` picks, bit for bit the one `initial_states`
        draws with it (``n = 1``, no margin), with the candidates of all tested at once (a
        vector env's resets); ``rd``: the road of each (a batch of ``len(rows)``) or of all.
        None where the set is the dynamic car's own, which `initial_states` draws as arrays."""
        if self.tyres is not None and init_set in tyre_lane.TYRE_BARRIERS:
            return None
        if not self.curved:
            return lane.one_state_each(init_set, generators, rows, self.p, self.u_max)
        ahead, room = self._steering_at_start(
            rd, np.zeros(len(rows)) if rd.kappa.ndim == 2 else 0.0
        )
        states = lane.one_state_each(init_set, generators, rows, self.narrowed, room)
        states[:, 2] += ahead
        return states

    def within(self, margin: float) -> Params:
        """The narrowed lane's parameters, narrowed by ``margin`` (m) more on each side."""
        if not margin:
            return self.narrowed if self.curved else self.p
        return road.lane_within(self.p, self.kappa_max, margin)

    def observation_bounds(self, u_max: float) -> NDArray[np.float32]:
        big = np.finfo(np.float32).max
        extra = (
            []
            if self.preview is None
            else [road.KAPPA_MAX, road.SLOPE_MAX] + [road.KAPPA_MAX] * len(self.preview)
        )
        return np.array([big, big, u_max, *extra], dtype=np.float32)

    def observe(self, state: Any, s: Scalar, rd: Road) -> NDArray[np.float32]:
        """``[y_R, psi, e]``, then with a preview ``kappa(s)``, ``dkappa/ds(s)`` and ``kappa`` at
        each preview distance ahead: ``(obs,)`` or ``(N, obs)``."""
        if self.preview is None:
            return np.asarray(state, dtype=np.float32)
        columns = [road.curvature(rd, s), road.curvature_slope(rd, s)]
        columns += [road.curvature(rd, s + d) for d in self.preview]
        extra = np.stack(np.broadcast_arrays(*columns), axis=-1)
        return np.concatenate([np.asarray(state), extra], axis=-1).astype(np.float32)

    def info(self, s: Scalar, rd: Road) -> dict[str, Any]:
        """The info keys of a curved road: the arc length and the curvature there."""
        if not self.curved:
            return {}
        batch = isinstance(s, np.ndarray) and s.ndim == 1
        return {"s": s, "curvature": (self.batch_curvature if batch else road.curvature)(rd, s)}


STEP_KEYS = ("clipped", "u", "reward_center", "reward_steer", "reward_rate")
"""What a step's info holds of its `Transition` beside the
safety keys of `safety_info`."""


def safety_info(h: Any, margin: Any) -> dict[str, Any]:
    """The safety keys of a reset's or a step's info: the lane CBF ``h``, the margin, whether
    the car is out of the lane (``violation``) and its cost (1.0 if so), for one car or many."""
    violation = ops.short_of(margin, 0.0)
    cost = violation.astype(np.float64) if isinstance(violation, np.ndarray) else float(violation)
    return {"h": h, "margin": margin, "violation": violation, "cost": cost}


def step_info(t: lane.Transition) -> dict[str, Any]:
    """The info of a step from its transition: the keys of `safety_info` and `STEP_KEYS`,
    written out (a single env's step builds it every time)."""
    violation = ops.short_of(t.margin, 0.0)
    cost = violation.astype(np.float64) if isinstance(violation, np.ndarray) else float(violation)
    return {
        "h": t.h,
        "margin": t.margin,
        "violation": violation,
        "cost": cost,
        "clipped": t.clipped,
        "u": t.u,
        "reward_center": t.reward_center,
        "reward_steer": t.reward_steer,
        "reward_rate": t.reward_rate,
    }


def fleet_of(plant: Plant, p: Params, dt: float, n: int, single: bool = False) -> Fleet:
    """The fleet of ``n`` cars of the plant options ``plant``: its periods compiled where the
    `fast` extra is installed (car by car for a vector env, one call a step for the single
    env; the same numbers, tested), numpy or floats otherwise. Without an option, numba is not
    even imported."""
    compiled = None if plant.default else _compiled()
    if compiled is None:
        return Fleet(plant, p, dt, n, single=single)
    one_car = None if plant.model == "kinematic" else compiled.single_period
    return Fleet(plant, p, dt, n, single, compiled.batch_period, one_car)


def _compiled() -> Any:
    """`lanekeep_env.compiled` if numba is installed (the ``fast`` extra), else None."""
    from lanekeep_env import compiled  # numba's import is slow: only where it is used

    return compiled if compiled.numba is not None else None


def _preview(preview: Sequence[float] | None) -> tuple[float, ...] | None:
    """The preview distances as floats; ``()`` observes ``kappa`` and ``dkappa/ds`` only."""
    if preview is None:
        return None
    if isinstance(preview, (str, bytes)) or np.ndim(preview) != 1:
        raise TypeError(f"curvature_preview={preview!r}: must be a sequence of distances (m)")
    return tuple(
        checks.in_range("curvature_preview", d, 0.0, MAX_PREVIEW, "m", low_open=False)
        for d in np.asarray(preview).tolist()
    )
