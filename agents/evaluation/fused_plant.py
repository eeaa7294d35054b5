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

from lanekeep_env import compiled
from lanekeep_env.core.params import Params
from lanekeep_env.model import vehicle
from lanekeep_env.plant import Plant, motion
from lanekeep_env.plant.fleet import Fleet
from lanekeep_env.plant.motion import FlatMotion, flat_motion

Array = NDArray[np.float64]


class PlantSpec(NamedTuple):
    """What of a car's plant the fused loop is compiled for: its state size (3, or 5 with the
    chassis), whether it reads noisy sensors (and the filter them, unless ``true_state``), its
    disturbance's profile (None, ``"constant"``, ``"gusts"``) and whether a rate limit acts."""

    size: int
    noisy: bool
    disturbance: str | None
    rate: bool
    true_state: bool


class PlantArrays(NamedTuple):
    """A fused cell's car as the loop reads it: the flat motion's matrices end to end
    (``coefficients``) and its numbers (``scalars``: the `FlatMotion`'s, then the
    disturbance's amplitude), each episode's gusts ``(E, G)``, one every ``every`` periods,
    and its noise ``(E, steps, 3)``."""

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


def spec_of(plant: Plant, true_state: bool) -> PlantSpec | None:
    """The loop's variant for ``plant``: None for model (3) alone (the straight path's own)."""
    if plant.default:
        return None
    return PlantSpec(
        vehicle.state_size(plant.tyres),
        plant.obs_noise is not None,
        None if plant.disturbance is None else str(plant.disturbance.profile),
        plant.steer_rate_max is not None,
        bool(true_state),
    )


def plant_arrays(
    plant: Plant, car: Params, dt: float, states: Array, steps: int, seed: int
) -> tuple[PlantArrays, Array]:
    """What the loop reads of the car of episodes from ``states`` ``(E, 3)``, episode ``i``
    drawing with the generator of seed ``seed + i`` as the vector env seeds it, and the rows
    its chassis starts with ``(size - 3, E)``."""
    fm = flat_motion(motion.motion(plant, car, plant.tyres, dt), dt)
    fleet, dist = Fleet(plant, car, dt, len(states)), plant.disturbance
    draws = plant.obs_noise is not None or (dist is not None and dist.profile == "gusts")
    rngs = [seeding.np_random(seed + i)[0] for i in range(len(states))] if draws else []
    gusts, noise = fleet.schedule(rngs, steps) if draws else (np.zeros((0, 0)), np.zeros(0))
    chassis = np.zeros((0, len(states)))
    if plant.tyres is not None:  # steady cornering at the start, as the envs begin
        chassis = np.array(vehicle.steady_chassis(states[:, 2], car, plant.tyres))
    scalars = [fm.xi, fm.V, fm.rate or 0.0, fm.substeps, fm.h, fm.decay, fm.period_decay]
    arrays = PlantArrays(
        np.concatenate([fm.Phi, fm.Gamma, fm.hold_state, fm.hold_inputs]),
        np.array([*scalars, 0.0 if dist is None else dist.amplitude], dtype=np.float64),
        gusts if gusts.size else np.zeros((len(states), 1)),
        fleet.gust_every,
        noise if noise.size else np.zeros((1, 1, 3)),
    )
    return arrays, chassis


NO_PLANT = PlantArrays(np.zeros(1), np.zeros(8), np.zeros((1, 1)), 1, np.zeros((1, 1, 3)))
"""The arrays of model (3) alone: nothing the loop reads."""


CHASSIS_ROW = 15
"""The first row of a block that holds the dynamic model's chassis ``(v, r)``."""


def plant_rules(spec: PlantSpec | None, advance: Any) -> tuple[Any, Any, Any, Any, Any]:
    """The compiled rules of ``spec``'s plant (None: model (3) alone, moved by ``advance``):
    ``motion_of(coefficients, scalars)`` (its `FlatMotion`, once a block), ``state_of(x, j)``
    and ``keep_chassis(x, j, z)`` (the car's rows of a block), ``sensed(s, noise, e, k)`` (what
    its sensors read) and ``moved(m, fm, z, u, gusts, amplitude, i, k, every, at, grid, tables, e,
    travel)`` (one period, under the period's disturbance; ``i`` the episode, ``k`` the
    period)."""
    jit = compiled.require_numba().njit(inline="always", error_model="numpy")
    if spec is None:
        return (
            jit(lambda coefficients, scalars: 0.0),
            jit(lambda x, j: (x[0, j], x[1, j], x[2, j])),
            jit(lambda x, j, z: None),
            jit(lambda s, noise, e, k: s),
            _moved_by(jit, advance),
        )
    return (
        _motion_of(jit, spec.size),
        _state_of(jit, spec.size),
        _keep_chassis(jit, spec.size),
        _sensed(jit, spec.noisy),
        _moved(jit, spec),
    )


def _motion_of(jit: Any, size: int) -> Any:
    """The `FlatMotion` from the arrays, its matrices as tuples of numbers: held in registers
    through the vector loop (read from an array, LLVM must allow for the block's stores)."""
    body = size - 1
    ends = np.cumsum([0, size * size, 2 * size, body * body, 3 * body]).tolist()
    a, b, c, d, last = ends
    n_phi, n_gamma, n_state, n_inputs = (ends[i + 1] - ends[i] for i in range(4))
    from numba.np.unsafe.ndarray import to_fixed_tuple  # numba is there: this compiles

    tupled: Any = to_fixed_tuple  # an intrinsic: typed by numba, not by its Python signature

    def motion_of(coefficients: Any, scalars: Any) -> Any:
        return FlatMotion(
            tupled(coefficients[a:b], n_phi),
            tupled(coefficients[b:c], n_gamma),
            tupled(coefficients[c:d], n_state),
            tupled(coefficients[d:last], n_inputs),
            scalars[0],
            scalars[1],
            scalars[2],
            False,
            int(scalars[3]),
            scalars[4],
            scalars[5],
            scalars[6],
        )

    return jit(motion_of)


def _state_of(jit: Any, size: int) -> Any:
    row = CHASSIS_ROW
    if size == 3:
        return jit(lambda x, j: (x[0, j], x[1, j], x[2, j]))
    return jit(lambda x, j: (x[0, j], x[1, j], x[2, j], x[row, j], x[row + 1, j]))


def _keep_chassis(jit: Any, size: int) -> Any:
    row = CHASSIS_ROW

    def keep(x: Any, j: int, z: Any) -> None:
        x[row, j], x[row + 1, j] = z[3], z[4]

    return jit(lambda x, j, z: None) if size == 3 else jit(keep)


def _sensed(jit: Any, noisy: bool) -> Any:
    def sensed(s: Any, noise: Any, i: int, k: int) -> Any:  # the state plus its noise
        e = min(i, noise.shape[0] - 1)  # a padded episode reads the last one's
        return (s[0] + noise[e, k, 0], s[1] + noise[e, k, 1], s[2] + noise[e, k, 2])

    return jit(sensed) if noisy else jit(lambda s, noise, e, k: s)


def _moved(jit: Any, spec: PlantSpec) -> Any:
    """One period of the car under the period's disturbance. Each choice is made here, in
    Python: a branch left in the loop, even one never taken, stopped LLVM vectorising it."""
    disturbed = _disturbance_rule(jit, spec.disturbance)
    period = motion.one_period if spec.rate else _exact_rule(jit)

    def moved(
        m: Any,
        fm: Any,
        z: Any,
        u: float,
        gusts: Any,
        amplitude: float,
        i: int,
        k: int,
        every: int,
        at: float,
        grid: Any,
        tables: Any,
        e: int,
        travel: float,
    ) -> Any:
        return period(fm, z, u, disturbed(gusts, amplitude, i, k, every))

    return jit(moved)


def _exact_rule(jit: Any) -> Any:
    return jit(lambda fm, z, u, d: motion.exact_period(fm, motion.steered(z, u, fm.xi), u, d))


def _disturbance_rule(jit: Any, profile: str | None) -> Any:
    """The disturbance over period ``k`` of episode ``i``: the gust in force (a padded
    episode reads the last one's), the constant ``amplitude``, or none."""

    def gust(gusts: Any, amplitude: float, i: int, k: int, every: int) -> float:
        return gusts[min(i, gusts.shape[0] - 1), k // every]

    if profile == "gusts":
        return jit(gust)
    if profile == "constant":
        return jit(lambda gusts, amplitude, i, k, every: amplitude)
    return jit(lambda gusts, amplitude, i, k, every: 0.0)


def _moved_by(jit: Any, advance: Any) -> Any:
    def moved(
        m: Any,
        fm: Any,
        z: Any,
        u: float,
        gusts: Any,
        amplitude: float,
        i: int,
        k: int,
        every: int,
        at: float,
        grid: Any,
        tables: Any,
        e: int,
        travel: float,
    ) -> Any:
        return advance(m, z, u, at, grid, tables, e, travel)

    return jit(moved)
