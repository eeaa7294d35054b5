"""The plant options on the fused path: the car that drives, where it is not model (3) alone.

A fused cell's car is any linear car of `lanekeep_env.plant` on the straight road: model (3) or
the dynamic model with its tyres, with a disturbance (constant or gusts), a steering-rate limit
and observation noise. Its period is `lanekeep_env.plant.motion.one_period` (the function the
envs call), on the car's components ``(y_R, psi, e)`` and, for the dynamic model, its chassis
``(v, r)``, two more rows of a block.

What a car draws (gusts, noise) does not depend on how it drives, so it is drawn before the
loop, with each episode's own generator and in the order the vector env draws it
(`lanekeep_env.plant.fleet.Fleet.schedule`), and the loop reads it: the fused path and the
numpy path see the same gusts and the same noise, and agree bit for bit.

Not fused (the numpy path runs them): the kinematic model (its ``V sin(psi)`` in substeps),
randomised cars (a motion per episode), a disturbance given as a function of time, and curved
roads with plant options (which the envs do not run either).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from agents.evaluation.kept import Kept
from lanekeep_env import compiled
from lanekeep_env.core.params import Params
from lanekeep_env.model import vehicle
from lanekeep_env.plant import Plant, motion
from lanekeep_env.plant.fleet import Fleet
from lanekeep_env.plant.motion import flat_motion

Array = NDArray[np.float64]


class PlantSpec(NamedTuple):
    """What of a car's plant the fused loop is compiled for: its state size (3, or 5 with the
    chassis), whether it reads noisy sensors (and the filter them, unless ``true_state``), its
    disturbance's profile (None, ``"constant"``, ``"gusts"``) and, where a rate limit acts, the
    substeps of a period (0: none; compiled as a constant, so that they are unrolled)."""

    size: int
    noisy: bool
    disturbance: str | None
    rate: int
    true_state: bool


class PlantArrays(NamedTuple):
    """A fused cell's car as the loop reads it: the flat motion's matrices end to end
    (``coefficients``) and its numbers (``scalars``: the `FlatMotion`'s, then the
    disturbance's amplitude), each episode's gusts ``(G, E')``, one every ``every`` periods,
    and its noise ``(steps, 3, E')`` (`plant_arrays`)."""

    coefficients: Array
    scalars: Array
    gusts: Array
    every: int
    noise: Array


class Sensed(NamedTuple):
    """A fused cell's plant: its options, the seed of its first episode's generator (episode
    ``i`` draws with ``seed + i``) and whether its filter reads the true state, not the
    sensors."""

    plant: Plant
    seed: int
    true_state: bool


def fusable(plant: Plant) -> bool:
    """Whether the fused path runs this plant (see the module docstring)."""
    dist = plant.disturbance
    return (
        plant.model in ("linear", "dynamic")
        and not plant.randomize
        and (dist is None or dist.profile in ("constant", "gusts"))
    )


def spec_of(plant: Plant, true_state: bool, dt: float) -> PlantSpec | None:
    """The loop's variant for ``plant`` at the period ``dt``: None for model (3) alone (the
    straight path's own)."""
    if plant.default:
        return None
    return PlantSpec(
        vehicle.state_size(plant.tyres),
        plant.obs_noise is not None,
        None if plant.disturbance is None else str(plant.disturbance.profile),
        0 if plant.steer_rate_max is None else motion.substeps_of(dt),
        bool(true_state),
    )


def plant_arrays(
    plant: Plant, car: Params, dt: float, states: Array, steps: int, seed: int, padded: int
) -> tuple[PlantArrays, Array]:
    """What the loop reads of the car of episodes from ``states`` ``(E, 3)``, episode ``i``
    drawing with the generator of seed ``seed + i`` as the vector env seeds it, and the rows
    its chassis starts with ``(size - 3, E)``. The draws (`drawn`) cover at least the
    ``padded`` episodes of whole blocks (a padded episode's results are dropped)."""
    fm = flat_motion(motion.motion(plant, car, plant.tyres, dt), dt)
    gusts, noise = drawn(plant, car, dt, seed, padded, steps)
    chassis = np.zeros((0, len(states)))
    if plant.tyres is not None:  # steady cornering at the start, as the envs begin
        chassis = np.array(vehicle.steady_chassis(states[:, 2], car, plant.tyres))
    dist = plant.disturbance
    coefficients, scalars = compiled.motion_arrays(fm)
    arrays = PlantArrays(
        coefficients,
        np.append(scalars, 0.0 if dist is None else dist.amplitude),
        gusts,
        Fleet(plant, car, dt, 0).gust_every,
        noise,
    )
    return arrays, chassis


KEEP = 300_000_000
"""Bytes of draws `drawn` keeps, beside the last set however big: the noise of 10^4 episodes
of 1000 steps is 240 MB, gusts are a few hundred kB."""
_DRAWN = Kept(KEEP, lambda drawn: drawn[0].nbytes + drawn[1].nbytes)
"""The last draws made (`drawn`), oldest first: a map's cells share them."""


def drawn(
    plant: Plant, car: Params, dt: float, seed: int, episodes: int, steps: int
) -> tuple[Array, Array]:
    """`lanekeep_env.plant.fleet.Fleet.schedule` of at least ``episodes`` episodes from
    ``seed``, with the episodes last (gusts ``(G, E)``, noise ``(steps, 3, E)``), so that the
    vector loop reads them in stride; ``(1, 1)`` and ``(1, 3, 1)`` where there are none. Kept:
    episode ``i`` draws with seed ``seed + i`` whatever the count, so a cell of no more
    episodes with the same seed and plant (as a map runs them) reads the first of the last."""
    dist = plant.disturbance
    if plant.obs_noise is None and (dist is None or dist.profile != "gusts"):
        return np.zeros((1, 1)), np.zeros((1, 3, 1))
    key = (plant.disturbance, plant.obs_noise, dt, seed, steps)
    kept = _DRAWN.get(key)
    if kept is None or kept[0].shape[-1] < episodes or kept[1].shape[-1] < episodes:
        rngs = [seeding.np_random(seed + i)[0] for i in range(episodes)]
        gusts, noise = Fleet(plant, car, dt, 0).schedule(rngs, steps)
        _DRAWN.limit = KEEP
        _DRAWN.keep(
            key,
            (
                np.ascontiguousarray(gusts.T) if gusts.size else np.zeros((1, episodes)),
                np.ascontiguousarray(np.moveaxis(noise, 0, -1))
                if noise.size
                else np.zeros((1, 3, episodes)),
            ),
        )
    return _DRAWN[key]


NO_PLANT = PlantArrays(np.zeros(1), np.zeros(8), np.zeros((1, 1)), 1, np.zeros((1, 3, 1)))
"""The arrays of model (3) alone: nothing the loop reads."""


CHASSIS_ROW = 15
"""The first row of a block after the state, the statistics and the position."""


class Layout(NamedTuple):
    """The rows a plant adds to a block (-1: none): the dynamic model's chassis ``(v, r)``;
    three scratch rows for the commands of a car whose loop is split (`split`); the gust in
    force and this period's noise, fed from the draws before each step, so that the vector
    loop reads its rows alone (a load from another array stopped LLVM vectorising it)."""

    chassis: int
    control: int
    gust: int
    noise: int
    rows: int


def split(spec: PlantSpec | None) -> bool:
    """Whether the filter, the car and the scoring run in loops of their own: the filter, the
    statistics and a 5 x 5 period, or a gust or noise read from their rows, in one loop body,
    LLVM did not vectorise (3 to 5x slower)."""
    return spec is not None and (spec.size > 3 or spec.noisy or spec.disturbance == "gusts")


def layout_of(spec: PlantSpec | None) -> Layout:
    """Where the rows of ``spec``'s plant go."""
    row, places = CHASSIS_ROW, []
    for count in (
        0 if spec is None else spec.size - 3,
        3 if split(spec) else 0,
        1 if spec is not None and spec.disturbance == "gusts" else 0,
        3 if spec is not None and spec.noisy else 0,
    ):
        places.append(row if count else -1)
        row += count
    chassis, control, gust, noise = places
    return Layout(chassis, control, gust, noise, row)


def plant_rules(spec: PlantSpec | None, advance: Any) -> tuple[Any, ...]:
    """The compiled rules of ``spec``'s plant (None: model (3) alone, moved by ``advance``):
    ``motion_of(coefficients, scalars)`` (its `FlatMotion`, once a block), ``state_of(x, j)``
    and ``keep_chassis(x, j, z)`` (the car's rows of a block), ``feed(x, k, first, gusts,
    noise, every)`` (the draws of period ``k`` into their rows), ``sensed(x, j, s)`` (what its
    sensors read) and ``moved(m, fm, z, u, x, j, amplitude, ahead)``
    (one period, under the period's disturbance)."""
    jit = compiled.require_numba().njit(inline="always", error_model="numpy")
    at = layout_of(spec)
    if spec is None:
        return (
            jit(lambda coefficients, scalars: 0.0),
            jit(lambda x, j: (x[0, j], x[1, j], x[2, j])),
            jit(lambda x, j, z: None),
            jit(lambda x, k, first, gusts, noise, every: None),
            jit(lambda x, j, s: s),
            _moved_by(jit, advance),
        )
    return (
        compiled.motion_from_arrays(spec.size),
        _state_of(jit, at.chassis),
        _keep_chassis(jit, at.chassis),
        _feed(jit, at),
        _sensed(jit, at.noise),
        _moved(jit, spec, at.gust),
    )


def _state_of(jit: Any, row: int) -> Any:
    if row < 0:
        return jit(lambda x, j: (x[0, j], x[1, j], x[2, j]))
    return jit(lambda x, j: (x[0, j], x[1, j], x[2, j], x[row, j], x[row + 1, j]))


def _keep_chassis(jit: Any, row: int) -> Any:
    def keep(x: Any, j: int, z: Any) -> None:
        x[row, j], x[row + 1, j] = z[3], z[4]

    return jit(lambda x, j, z: None) if row < 0 else jit(keep)


def _feed(jit: Any, at: Layout) -> Any:
    gust_row, noise_row = at.gust, at.noise

    def feed(x: Any, k: int, first: int, gusts: Any, noise: Any, every: int) -> None:
        if gust_row >= 0 and k % every == 0:  # a new gust from this period on
            for j in range(x.shape[1]):
                x[gust_row, j] = gusts[k // every, first + j]
        if noise_row >= 0:
            for c in range(3):
                for j in range(x.shape[1]):
                    x[noise_row + c, j] = noise[k, c, first + j]

    return jit(feed)


def _sensed(jit: Any, row: int) -> Any:
    def sensed(x: Any, j: int, s: Any) -> Any:  # the state plus its noise
        return (s[0] + x[row, j], s[1] + x[row + 1, j], s[2] + x[row + 2, j])

    return jit(lambda x, j, s: s) if row < 0 else jit(sensed)


def _moved(jit: Any, spec: PlantSpec, gust_row: int) -> Any:
    """One period of the car under the period's disturbance: the gust in force (its row),
    the constant ``amplitude``, or none. Each choice is made here, in Python: a branch left in
    the loop, even one never taken, stopped LLVM vectorising it."""
    period = compiled.vector_period_rule(spec.rate)
    if spec.disturbance == "gusts":
        disturbed = jit(lambda x, j, amplitude: x[gust_row, j])
    elif spec.disturbance == "constant":
        disturbed = jit(lambda x, j, amplitude: amplitude)
    else:
        disturbed = jit(lambda x, j, amplitude: 0.0)

    def moved(
        m: Any,
        fm: Any,
        z: Any,
        u: float,
        x: Any,
        j: int,
        amplitude: float,
        ahead: Any,
    ) -> Any:
        return period(fm, z, u, disturbed(x, j, amplitude))

    return jit(moved)


def _moved_by(jit: Any, advance: Any) -> Any:
    def moved(
        m: Any,
        fm: Any,
        z: Any,
        u: float,
        x: Any,
        j: int,
        amplitude: float,
        ahead: Any,
    ) -> Any:
        return advance(m, z, u, ahead)

    return jit(moved)
