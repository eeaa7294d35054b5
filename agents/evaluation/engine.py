"""Violation rates of a controller under each filter: the engine behind ``scripts/evaluate.py``.

A `Cell` fixes a controller, a task, a filter, the car, the road, the
initial-state set and the number of episodes. `evaluate` runs its episodes side by side,
each until the car leaves the lane (``center``) or the 10 s time limit, accumulating
`EpisodeStats`, and `summarize` turns them into the row.

Two paths give the same statistics: ``"numpy"`` steps the vector env under the vector filter
with any policy that has ``predict``; ``"fused"`` (`agents.evaluation.fused`, the ``fast`` extra)
runs controllers with a pure ``command`` on the linear model in one compiled loop over the same pure
functions, on straight and curved roads. ``"auto"`` takes the fused path where it can and
numba is installed.

Which cells go where: the fused path runs the ``center`` task with a controller that has the
project's pure ``command`` and ``gains`` (the named ``linear``, ``limit``, ``bangbang``, or an
object or class of one's own written so), for model (3) with any car parameters on any road (a
name, a ``Road``, a ``RandomRoads``), and for every linear car of the plant options on the
straight road: the dynamic model, a disturbance (constant or gusts), a steering-rate limit and
observation noise (`agents.evaluation.fused_plant`), with a filter of model (3) or, on the
dynamic car, one designed on the tyre model (``filter_model="dynamic"``, reading the chassis too).
The numpy path runs everything else: ``random``, a model ``.zip``, a controller with ``predict``
alone, the ``kinematic`` model, randomised cars and the ``track`` task.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from agents.controllers.rollout import Policy
from agents.controllers.scripted import CONTROLLERS
from agents.controllers.specs import controller_name
from agents.evaluation import fused, policies, roads, statistics
from agents.evaluation.cells import FILTER_NAMES, Cell
from agents.evaluation.fused_plant import Sensed, fusable
from agents.evaluation.kept import Kept
from agents.evaluation.statistics import EpisodeStats
from agents.rl.tasks import TrackTask
from agents.rl.vector_tasks import VectorTrackTask
from lanekeep_env import compiled
from lanekeep_env.core import checks
from lanekeep_env.envs.course import ROAD_PREVIEW
from lanekeep_env.envs.env import LaneKeepLagEnv
from lanekeep_env.envs.vector import LaneKeepLagVectorEnv
from lanekeep_env.road.centerline import Road
from wrappers import arguments
from wrappers.vector import FILTERS

PATHS = ("auto", "numpy", "fused")


def initial_states(cell: Cell) -> NDArray[np.float64]:
    """The cell's initial states: drawn from its set for the car's true parameters, in the lane
    narrowed by the filter's margin (the filter's own safe set: outside it, no margin helps).
    Kept for the cells that draw the same (up to `STARTS_KEPT` bytes): a map's filters and
    controller groups start from the same states, and a tyre set rejects 99 draws in 100."""
    course = cell.car().course  # every road of a cell starts straight: kappa(0) = 0
    what = (cell.init_set, cell.episodes, cell.seed, cell.starts_within)
    key = (*what, course.p, course.u_max, course.tyres, course.spec)
    if key not in _STARTS:
        rng = np.random.default_rng(cell.seed)
        states = course.initial_states(
            cell.init_set, cell.episodes, rng, course.draw(rng), cell.starts_within
        )
        states.flags.writeable = False
        _STARTS.limit = STARTS_KEPT
        _STARTS.keep(key, states)
    return _STARTS[key].copy()


STARTS_KEPT = 100_000_000
"""Bytes of initial states `initial_states` keeps beside the last set (24 B a state: 400 sets
of 10^4 episodes)."""
_STARTS = Kept(STARTS_KEPT, lambda states: states.nbytes)


def evaluate(cell: Cell, policy: Policy | None = None, path: str = "auto") -> EpisodeStats:
    """Run the cell's episodes, side by side, each to the lane's edge (`center`) or the 10 s
    time limit.

    Args:
        cell: what to run: controller, filter, car, road, initial-state set, episodes.
        policy: anything with stable-baselines3's `predict` (a trained model from
            `agents.load`), in place of the cell's controller; None: the cell's, built by
            `agents.evaluation.policies.cell_policy`. A policy trained on the straight road
            (its `run.json` says so) on a curved cell's road runs with a UserWarning, and a
            filter whose proof does not cover the cell's car (a disturbance bound below its
            gusts, `rate_invariant` on a car that is not model (3)) with an
            `UncoveredCarWarning`, on either path.
        path: `"numpy"` (the vector env under the vector filter, any policy), `"fused"`
            (one compiled loop; the `fast` extra, the linear model, a pure command) or
            `"auto"` (fused where it can run).

    Returns:
        The accumulated statistics of every episode (see `summarize` for the row).

    Raises:
        TypeError: `cell` is no `Cell`, or `policy` has no `predict`.
        ValueError: `path="fused"` for a cell it cannot run, an unknown `path`, or a policy
            that takes another observation than the cell's env gives.
        ImportError: `path="fused"` without numba (`pip install 'lanekeep-lag[fast]'`).
    """
    if not isinstance(cell, Cell):
        raise TypeError(f"cell={cell!r}: must be an agents.evaluation.Cell")
    checks.choice("path", path, PATHS)
    if policy is not None and not callable(getattr(policy, "predict", None)):
        raise TypeError(f"policy={policy!r}: needs stable-baselines3's predict(observation, ...)")
    if path == "fused":
        compiled.require_numba()
    car = cell.car()
    if policy is None:
        policy = policies.cell_policy(cell)
    check_observation(cell, policy)
    policies.warn_unseen_road(cell, policy)
    states = initial_states(cell)
    design = cell.design()
    if design is not None:  # what the filter's proofs do not cover, said on either path
        arguments.warn_uncovered_car("evaluate", design, car, cell.true_state)
    fusable = runs_fused(cell, policy)
    if path == "fused" or (path == "auto" and fusable):
        if not fusable:
            raise ValueError(f"path='fused' cannot run {cell}: it needs {FUSED_NEEDS}")
        roads = (episode_roads(cell), car.course.narrowed) if car.course.curved else None
        plant = Sensed(car.plant, cell.seed, cell.true_state)
        return fused.run(
            policy,
            cell.design(),
            car.params,
            car.dt,
            car.u_max,
            states,
            car.max_steps,
            roads,
            plant,
        )
    return run_numpy(cell, policy, states)


FUSED_NEEDS = (
    "numba (pip install 'lanekeep-lag[fast]'), model (3) or the dynamic model (not kinematic, "
    "not randomised), a filter of model (3) (or of the tyre model, on the dynamic car; an "
    "every-instant filter of the tyre model, or with a preview, runs in numpy), the center task "
    "and a controller with a pure command (linear, limit, bangbang)"
)
"""What the fused path needs of a cell (`runs_fused`), for the errors that refuse one."""


def runs_fused(cell: Cell, policy: Policy | None = None) -> bool:
    """Whether the fused path can run the cell (with ``policy`` for its controller)."""
    if policy is None:
        if isinstance(cell.controller, str) and cell.controller.endswith(".zip"):
            return False  # a model: never fused, and not loaded to be told so
        policy = policies.cell_policy(cell)
    design, plant = cell.design(), cell.car().plant
    return (
        fusable(plant)
        and (design is None or design.tyres is None or plant.tyres is not None)  # its chassis
        and (design is None or design.instants is None or design.compiles_every_instant)
        and fused.supports(policy, cell.task)
    )


def run_numpy(
    cell: Cell,
    policy: Policy,
    states: NDArray[np.float64],
    watch: Callable[[dict[str, Any], NDArray[np.bool_]], None] | None = None,
) -> EpisodeStats:
    """The episodes stepped together through the vector env and the vector filter;
    ``watch(info, running)``, where given, sees each step's info and which episodes it
    stepped (a measurement beyond the statistics, e.g. the filter's own barrier)."""
    kwargs = cell.env_kwargs(preview=observation_preview(policy, cell))
    env: Any = LaneKeepLagVectorEnv(len(states), autoreset_mode="Disabled", **kwargs)
    if cell.filter != "none":
        with warnings.catch_warnings():  # `evaluate` says what its proofs do not cover
            warnings.simplefilter("ignore", arguments.UncoveredCarWarning)
            env = FILTERS[cell.filter](env, design=cell.design(), true_state=cell.true_state)
    if cell.task == "track":
        env = VectorTrackTask(env, seed=cell.seed)
    # Randomised cars draw their own states, from their own sets, with their own box.
    options = {"init_set": cell.init_set} if cell.randomize else {"state": states}
    obs, info = env.reset(seed=cell.seed, options=options)
    car = env.unwrapped
    states = car.state.copy()
    stats = statistics.start(info["h"], states[:, 2], states[:, 0])
    alive = np.ones(len(states), dtype=bool)
    policy_state = None
    while alive.any():
        action, policy_state = policy.predict(obs, state=policy_state, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        y, e = car.state[:, 0], car.state[:, 2]
        after = (info["h"], y, e, info.get("tracking_error", np.abs(y)))
        stats = statistics.accumulate(
            stats,
            alive,
            info["violation"],
            info.get("singular", False),
            info.get("filter_active", False),
            after,
            cell.dt,
        )
        if watch is not None:
            watch(info, alive)
        alive &= ~(terminated | truncated)
    return stats


def episode_roads(cell: Cell) -> Road:
    """The road of each of the cell's episodes, as the vector env draws them at its seeded
    reset: episode ``i``'s random road from seed ``seed + i``; one road for all if fixed."""
    rngs = (seeding.np_random(cell.seed + i)[0] for i in range(cell.episodes))
    return cell.car().course.draw_each(list(rngs))


def observation_preview(policy: Policy, cell: Cell) -> tuple[float, ...] | None:
    """The curvature preview (m) of the observation ``policy`` takes: a trained model's is the
    one it was trained with (its ``run.json``), on any road; a model with an observation space
    of its own takes `ROAD_PREVIEW` on a curved road if its space
    is wider than the task's; a scripted controller takes it on every curved road (the linear
    one reads it)."""
    run = getattr(policy, "run", None)
    if isinstance(run, dict):
        preview = run.get("env_kwargs", {}).get("curvature_preview")
        return None if preview is None else tuple(preview)
    if not cell.car().course.curved:
        return None
    space = getattr(policy, "observation_space", None)
    if space is not None and space.shape[-1] <= 3 + 2 * (cell.task == "track"):
        return None
    return ROAD_PREVIEW


def check_observation(cell: Cell, policy: Policy | None) -> None:
    """A one-line ValueError, before any episode, if the env of ``cell`` gives ``policy`` an
    observation of another shape than the one it takes (its ``observation_space``)."""
    own = getattr(getattr(policy, "model", policy), "observation_space", None)
    if own is None:
        return
    preview = observation_preview(policy, cell)  # type: ignore[arg-type]
    env: Any = LaneKeepLagEnv(**cell.env_kwargs(preview=preview), init_set=cell.init_set)
    if cell.task == "track":
        env = TrackTask(env)
    given = env.observation_space.shape
    if given != own.shape:
        raise ValueError(
            f"{controller_name(cell.controller)}: the policy takes observations of "
            f"shape {own.shape}, and task={cell.task!r} with curvature_preview="
            f"{preview} on road={roads.road_label(cell.road)!r} gives {given}"
        )


def summarize(cell: Cell, stats: EpisodeStats, controller: str | None = None) -> dict[str, Any]:
    """One output row: the cell's settings and its statistics.

    Args:
        cell: the cell that was run.
        stats: what `evaluate` returned for it.
        controller: the name the row gives the controller; by default the cell's.

    Returns:
        The cell's fields (a filter's own settings None where there is no filter, the
        feedforward None where the road is straight; the controller by its name, an object's
        as `module:Class`; the road by its name, with `road_json`, the JSON form of a road
        object, beside it), then the statistics: `episodes`,
        `violations`, `violation_rate` with its 95% Wilson interval `ci_low`/`ci_high`,
        `singular_rate`, `max_abs_delta_deg` and `mean_abs_delta_deg` (deg),
        `mean_abs_steering_rate_deg_s` (deg/s), `filter_active_fraction`, `min_h`,
        `mean_final_abs_y` and `mean_tracking_error` (m).
    """
    row: dict[str, Any] = {}
    for f in dataclasses.fields(cell):  # as they are: asdict would deep-copy a policy object
        row[f.name] = getattr(cell, f.name)
        if f.name == "road":
            row["road"] = roads.road_label(cell.road)
            row["road_json"] = None if isinstance(cell.road, str) else roads.road_record(cell.road)
    del row["xi_filter"]
    curved = cell.car().course.curved
    return {
        **row,
        "controller": controller or controller_name(cell.controller),
        "xi_filter": cell.assumed_xi if cell.filter != "none" else None,
        "feedforward": None if cell.filter == "none" or not curved else cell.feedforward,
        **statistics.summary(stats),
    }


__all__ = ["CONTROLLERS", "FILTER_NAMES", "Cell", "evaluate", "initial_states", "summarize"]
