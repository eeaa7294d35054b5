"""The per-episode state of the plant options for N cars: what a reset draws and a step moves.

The single env is a fleet of one, so that both envs run the same code (and agree car by car).
A `Fleet` holds each car's parameters (the env's, or drawn by ``randomize``), the
dynamic model's chassis ``(v, r)``, the gust in force, and the noise ahead; see
`lanekeep_env.plant` for what is drawn when.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core.params import Params
from lanekeep_env.model import barriers, dynamics, lane, vehicle
from lanekeep_env.plant.motion import (
    FlatMotion,
    as_floats,
    flat_motion,
    motion,
    one_period,
    propagate,
)
from lanekeep_env.plant.options import NOISE_CHUNK, Plant, car_params, stacked, with_rows

Array = NDArray[np.float64]
Rows = NDArray[np.intp]
Car = tuple[Params, Any]
"""A car's parameters and tyres (None: no tyres)."""
OnePeriod = Callable[[tuple[float, ...], float, float], tuple[float, ...]]
"""One car's period: its components, the held command and disturbance in, its components
one period later out."""


class Fleet:
    """N cars of ``plant`` with the env's parameters ``p``, stepped every ``dt`` s."""

    def __init__(
        self,
        plant: Plant,
        p: Params,
        dt: float,
        n: int,
        single: bool = False,
        propagator: Callable[..., Array] = propagate,
        one_car: Callable[[FlatMotion], OnePeriod] | None = None,
    ) -> None:
        self.plant, self.p, self.dt, self.single = plant, p, dt, single
        self.propagator = propagator  # motion.propagate, or the same compiled
        self.one_car = one_car or _in_floats  # a fleet of one's period, in floats or compiled
        self.cars: list[Params] = [p] * n
        self.tyres: list[Any] = [plant.tyres] * n
        self.chassis = np.zeros((n, 2))
        self.gusts = np.zeros(n)
        self.noise = np.zeros((n, NOISE_CHUNK, 3))
        self.motion = motion(plant, p, plant.tyres, dt)
        self.geometry: Any = p  # one Params, or per car (a ParamsRecord) where l varies
        self.applied = np.zeros(n)  # the disturbance of the last period
        self._own_rows: set[int] = set()  # the cars with parameters or tyres of their own
        self._flat: tuple[Any, FlatMotion] | None = None  # the motion flattened (`_flat_motion`)
        self._one: tuple[Any, OnePeriod] | None = None  # the single env's period (`one_car`)

    def __getstate__(self) -> dict[str, Any]:
        """The fleet without the single env's period, a closure over compiled code that does
        not pickle: the copy builds it again at its first step (`_advance_one`)."""
        return {**self.__dict__, "_one": None}

    def draw(self, rng: np.random.Generator, values: Mapping[str, Any]) -> Car:
        """A car's parameters for its next episode, drawn from the ranges with ``rng``, then
        ``values`` put in (a reset's ``params`` option); `commit` makes them its own."""
        drawn = {name: float(rng.uniform(low, high)) for name, low, high in self.plant.randomize}
        return car_params(self.plant, self.p, {**drawn, **values})

    def commit(self, rows: Rows, cars: Sequence[Car]) -> None:
        """The cars ``rows`` take ``cars`` (drawn by `draw`) for their next episode."""
        for row, (car, tyres) in zip(rows.tolist(), cars, strict=True):
            self.cars[row], self.tyres[row] = car, tyres
            if car is self.p and tyres is self.plant.tyres:
                self._own_rows.discard(row)
            else:
                self._own_rows.add(row)

    @property
    def own_cars(self) -> bool:
        """Whether a car has parameters (or tyres) other than the env's this episode."""
        return bool(self._own_rows)

    def geometry_with(self, rows: Rows, cars: Sequence[Car]) -> Any:
        """The geometry of every car, with the cars ``rows`` taking ``cars``."""
        every = list(self.cars)
        for row, (car, _) in zip(rows.tolist(), cars, strict=True):
            every[row] = car
        return self.geometry_of(every)

    def geometry_of(self, cars: Sequence[Params]) -> Any:
        """The geometry of ``cars``: the env's Params, or per car where a wheelbase differs."""
        return self.p if all(c.l == self.p.l for c in cars) else stacked(cars)

    def start(self, rows: Rows, states: Array, rngs: Sequence[np.random.Generator]) -> None:
        """The cars ``rows`` begin episodes from ``states`` ``(len(rows), 3)``: their models,
        their chassis in steady cornering at the state's steering, the first gust and noise."""
        own = not self._own_rows.isdisjoint(rows.tolist())
        if own or self.motion.per_car:
            self._own_models(rows)
        if self.plant.tyres is not None:
            cars = stacked([self.cars[i] for i in rows]) if own else self.p
            tyres = stacked([self.tyres[i] for i in rows]) if own else self.plant.tyres
            v, r = vehicle.steady_chassis(states[:, 2], cars, tyres)
            self.chassis[rows, 0], self.chassis[rows, 1] = v, r
        self._refill(rows, np.zeros(len(rows), dtype=np.int64), rngs)

    def _own_models(self, rows: Rows) -> None:
        """Each car's own motion and geometry: all of them the first time, then ``rows``."""
        every = np.arange(len(self.cars))
        if not self.motion.per_car:
            rows = every
        cars = [self.cars[i] for i in rows.tolist()]
        tyres = stacked([self.tyres[i] for i in rows]) if self.plant.tyres is not None else None
        moved = motion(self.plant, stacked(cars), tyres, self.dt)
        self.motion = moved if len(rows) == len(every) else self.motion.with_rows(rows, moved)
        if self.geometry is self.p:
            self.geometry = self.geometry_of(self.cars)
        else:  # per car already: only the rows change
            self.geometry = with_rows(self.geometry, rows, stacked(cars))

    def step(
        self,
        state: Array,
        command: Array,
        u_max: float,
        steps: NDArray[np.int64],
        live: NDArray[np.bool_],
        rngs: Sequence[np.random.Generator],
    ) -> lane.Transition:
        """One period of every car from ``state`` ``(N, 3)``, ``steps`` periods into its
        episode; the cars ``live`` draw what their next period needs (the rest restart)."""
        u = np.clip(command, -u_max, u_max)
        after = self._advance(state, u, self.disturbance(steps))
        before = (state[:, 0], state[:, 1], state[:, 2])
        t = self._scored(before, after, u, command, u_max, self.geometry)
        self._refill(np.flatnonzero(live), steps[live] + 1, rngs)
        return t

    def _advance(self, state: Array, u: Array, d: Array) -> tuple[Any, Any, Any]:
        """``(y_R, psi, e)`` of the cars one period on from ``state`` ``(N, 3)``, their
        chassis moved along; ``d`` is kept as the period's disturbance."""
        self.applied = d
        if self._own_kinematics:  # model (1) as the env propagates it, exact in psi and e
            before = (state[:, 0], state[:, 1], state[:, 2])
            return dynamics.propagate(before, u, self.p, self.dt, "kinematic")
        size = self._size
        z = self.propagator(
            np.concatenate([state, self.chassis], axis=1)[:, :size],
            u,
            d,
            self.motion,
            self.dt,
            self._flat_motion(),
        )
        self.chassis[:, : size - 3] = z[:, 3:]
        return z[:, 0], z[:, 1], z[:, 2]

    def _scored(
        self, before: Any, after: Any, u: Any, command: Any, u_max: float, geometry: Any
    ) -> lane.Transition:
        """The transition's reward (on the env's scales: the lane's and the steering limit's,
        every car's) and its h and margin for the cars' ``geometry``."""
        t = lane.score(before, after, u, command, self.p, self.dt, u_max)
        if geometry is self.p:
            return t
        return t._replace(
            h=barriers.lane_cbf(after, geometry), margin=lane.lane_margin(after, geometry)
        )

    def _advance_one(self, state: Array, before: Any, u: float, d: float) -> tuple[Any, Any, Any]:
        """`_advance` for a fleet of one: in Python floats where the car is the fleet's own
        (`motion.one_period`, a few microseconds), else as a batch of one."""
        if self._own_kinematics or self.motion.per_car:
            moved = self._advance(state[None], np.array([u]), np.array([d]))
            return float(moved[0][0]), float(moved[1][0]), float(moved[2][0])
        self.applied = np.array([d])
        if self._one is None or self._one[0] is not self.motion:
            self._one = (self.motion, self.one_car(self._flat_motion()))
        size = self._size
        z = self._one[1]((*before, *self.chassis[0].tolist())[:size], u, d)
        self.chassis[0, : size - 3] = z[3:]
        return z[0], z[1], z[2]

    def _flat_motion(self) -> FlatMotion:
        """`flat_motion` of the fleet's motion, made again only when the motion changes (a
        step would otherwise spend some 40 µs on it)."""
        if self._flat is None or self._flat[0] is not self.motion:
            self._flat = (self.motion, flat_motion(self.motion, self.dt))
        return self._flat[1]

    @property
    def _own_kinematics(self) -> bool:
        """The kinematic model with nothing that changes how it moves (noise, say): the env's
        own propagation, so that an option of the sensors leaves the car's path alone."""
        plant = self.plant
        return (
            plant.model == "kinematic"
            and plant.steer_rate_max is None
            and plant.disturbance is None
            and not self.motion.per_car
        )

    @property
    def _size(self) -> int:
        return vehicle.state_size(self.plant.tyres)

    def disturbance(self, steps: NDArray[np.int64]) -> Array:
        """Each car's disturbance over its period starting ``steps`` periods in."""
        dist = self.plant.disturbance
        n = len(steps)
        if dist is None:
            return np.zeros(n)
        if dist.profile == "constant":
            return np.full(n, dist.amplitude)
        if dist.profile == "gusts":
            return self.gusts.copy()
        t, profile = steps * self.dt, dist.profile
        assert callable(profile)
        raw = profile(float(t[0]) if self.single else t)
        value = np.asarray(raw)
        if value.dtype.kind not in "iuf":
            raise TypeError(
                f"disturbance profile returned {raw!r} at t={t[:3].tolist()} s: "
                "must be a real number (or one per car)"
            )
        if value.shape not in ((), (n,)):
            raise ValueError(
                f"disturbance profile returned shape {value.shape}: must be a "
                f"number or one per car, ({n},)"
            )
        value = np.broadcast_to(value.astype(np.float64), (n,))
        bound = abs(dist.amplitude) * (1.0 + 1e-9)  # a function's rounding is not a breach
        if not (np.all(np.isfinite(value)) and np.all(np.abs(value) <= bound)):
            raise ValueError(
                f"disturbance profile gave {value[:5].tolist()} at t={t[:5].tolist()}"
                f" s: must be finite and within amplitude={dist.amplitude}"
            )
        return value

    def measured(self, state: Array, steps: NDArray[np.int64]) -> Array:
        """What the cars' sensors read at ``steps``: the state plus its noise."""
        if self.plant.obs_noise is None:
            return state
        return state + self.noise[np.arange(len(steps)), steps % NOISE_CHUNK]

    def _refill(self, rows: Rows, steps: NDArray[np.int64], rngs: Sequence[Any]) -> None:
        """A new gust, and a chunk of noise, for the cars ``rows`` whose turn it is."""
        dist, noise = self.plant.disturbance, self.plant.obs_noise
        if dist is not None and dist.profile == "gusts":
            every = self.gust_every
            for row in rows[steps % every == 0].tolist():
                self.gusts[row] = rngs[row].uniform(-dist.amplitude, dist.amplitude)
        if noise is not None:  # after the gust: each car's generator draws in this order
            for row in rows[steps % NOISE_CHUNK == 0].tolist():
                self.noise[row] = rngs[row].normal(size=(NOISE_CHUNK, 3)) * noise

    @property
    def gust_every(self) -> int:
        """The periods a gust is held: its ``gust_period`` in whole periods, at least one."""
        dist = self.plant.disturbance
        return 1 if dist is None else max(1, round(dist.gust_period / self.dt))

    def schedule(self, rngs: Sequence[Any], steps: int) -> tuple[Array, Array]:
        """Every gust and noise vector of ``steps`` periods of episodes that start now, car
        ``i`` drawing with ``rngs[i]`` what `start` and `step` would have it draw, in their
        order (`_refill`'s: at each period due, the gust, then the noise): gusts ``(N, G)``,
        one for each `gust_every` periods, and noise ``(N, steps, 3)`` (empty where the plant
        has none). What a car draws does not depend on how it drives, so a compiled loop can
        read it ahead (`agents.evaluation.fused_plant`). A generator's draws come out the
        same in one call as one by one, so a car with one kind of draw makes one call."""
        n, dist, sigmas = len(rngs), self.plant.disturbance, self.plant.obs_noise
        gusty = dist is not None and dist.profile == "gusts"
        amplitude = dist.amplitude if dist is not None else 0.0
        gust_at = range(0, steps, self.gust_every) if gusty else range(0)
        noise_at = range(0, steps, NOISE_CHUNK) if sigmas is not None else range(0)
        gusts = np.empty((n, len(gust_at)))
        noise = np.empty((n, len(noise_at) * NOISE_CHUNK, 3))
        due = sorted([(t, 0) for t in gust_at] + [(t, 1) for t in noise_at])
        for i, rng in enumerate(rngs):
            if not noise_at:
                gusts[i] = rng.uniform(-amplitude, amplitude, size=len(gust_at))
            elif not gust_at:
                noise[i] = rng.normal(size=noise.shape[1:])
            else:
                for t, kind in due:
                    if kind == 0:
                        gusts[i, t // self.gust_every] = rng.uniform(-amplitude, amplitude)
                    else:
                        noise[i, t : t + NOISE_CHUNK] = rng.normal(size=(NOISE_CHUNK, 3))
        if sigmas is not None:
            noise *= sigmas  # as each chunk is scaled: elementwise
        return gusts, noise[:, :steps]

    @property
    def reports(self) -> bool:
        """Whether a step's info has keys of the plant's: the chassis, the disturbance."""
        return self.plant.tyres is not None or self.plant.disturbance is not None

    def step_info(self, rows: Any = slice(None)) -> dict[str, Any]:
        """`info` after a step, and the disturbance applied over it."""
        info: dict[str, Any] = self.info(rows)
        if self.plant.disturbance is not None:
            info["disturbance"] = float(self.applied[0]) if self.single else self.applied[rows]
        return info

    def info(self, rows: Any = slice(None)) -> dict[str, Any]:
        """The plant's info keys of the cars ``rows`` (floats for a fleet of one): the dynamic
        model's chassis."""
        if self.plant.tyres is None:
            return {}
        if self.single:
            v, r = self.chassis[0].tolist()
            return {"lateral_velocity": v, "yaw_rate": r}
        return {"lateral_velocity": self.chassis[rows, 0], "yaw_rate": self.chassis[rows, 1]}

    def step_one(
        self, state: Array, command: float, u_max: float, steps: int, rng: np.random.Generator
    ) -> lane.Transition:
        """`step` for a fleet of one, scored on floats: a state ``(3,)`` in, a transition
        of floats out (the single env's step, without arrays of one)."""
        u = min(max(command, -u_max), u_max)
        dist = self.plant.disturbance
        d = 0.0 if dist is None else float(self.disturbance(np.array([steps]))[0])
        before = (float(state[0]), float(state[1]), float(state[2]))
        after = self._advance_one(state, before, u, d)
        car = self.cars[0]
        t = self._scored(before, after, u, command, u_max, car if car.l != self.p.l else self.p)
        if self.plant.obs_noise is not None or (dist is not None and dist.profile == "gusts"):
            self._refill(np.zeros(1, dtype=np.intp), np.array([steps + 1]), [rng])
        return t


def _in_floats(fm: FlatMotion) -> OnePeriod:
    """`one_period` of the shared motion ``fm`` in Python floats (a few microseconds)."""
    floats = as_floats(fm)
    return lambda z, u, d: one_period(floats, z, u, d)
