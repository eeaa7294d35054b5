"""Violation rates of a controller under each filter: the engine behind ``scripts/evaluate.py``.

A :class:`Cell` fixes a controller, a task, a filter and the car (lag ``xi``, the lag
``xi_filter`` the filter assumes, speed ``V``, control period ``dt``, ``model``), the
initial-state set and the number of episodes. :func:`evaluate` runs its episodes side by side,
each until the car leaves the lane (``center``) or the 10 s time limit, and :func:`summarize`
turns the per-episode records into the row.

Two paths give the same records: ``"numpy"`` steps the vector env under the vector filter with any
policy that has ``predict``; ``"fused"`` (:mod:`agents.fused`, needs numba) runs the scripted
controllers on the linear model in one compiled loop over the same pure functions.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from agents.linear import LinearController
from agents.rollout import Policy
from agents.scripted import BangBang, ConstantCommand, RandomPolicy
from agents.tasks import TASKS, VectorTrackTask
from lanekeep_env import lane
from lanekeep_env.env import DEFAULT_DELTA_MAX
from lanekeep_env.params import Params
from lanekeep_env.vector import LaneKeepLagVectorEnv
from wrappers.vector import FILTERS

CONTROLLERS = ("linear", "random", "limit", "bangbang")
"""Named controllers: (4), uniform random commands, constant full lock, and bang-bang at full
lock switching every ``BANG_BANG_HALF_PERIOD`` seconds."""
FILTER_NAMES = ("none", *FILTERS)
BANG_BANG_HALF_PERIOD = 0.5
U_MAX = math.tan(DEFAULT_DELTA_MAX)
Z_95 = 1.959963984540054


@dataclass(frozen=True)
class Cell:
    """One evaluation: ``xi_filter=None`` means the filter assumes the car's lag."""

    controller: str = "linear"
    filter: str = "lccbf"
    xi: float = Params.xi
    xi_filter: float | None = None
    V: float = Params.V
    dt: float = 0.01
    model: str = "linear"
    init_set: str = "lccbf"
    episodes: int = 1000
    seed: int = 0
    sampled: bool = True
    task: str = "center"

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ValueError(f"task={self.task!r}: must be one of {TASKS}")
        if self.controller not in CONTROLLERS and not self.controller.endswith(".zip"):
            raise ValueError(
                f"controller={self.controller!r}: must be one of {CONTROLLERS} or a .zip"
            )
        if self.filter not in FILTER_NAMES:
            raise ValueError(f"filter={self.filter!r}: must be one of {FILTER_NAMES}")
        if self.init_set not in lane.INIT_SETS:
            raise ValueError(f"init_set={self.init_set!r}: must be one of {lane.INIT_SETS}")
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"episodes={self.episodes!r}: must be a positive int")
        car = self.env_kwargs()  # validates xi, V, dt and model as the env does
        LaneKeepLagVectorEnv(1, **car)
        if self.filter != "none":
            Params(xi=self.assumed_xi)
            FILTERS[self.filter].single.design_for(
                _Car(Params(xi=self.xi, V=self.V), self.dt), self.sampled, self.filter_kwargs()
            )

    @property
    def assumed_xi(self) -> float:
        return self.xi if self.xi_filter is None else self.xi_filter

    def env_kwargs(self) -> dict[str, Any]:
        kwargs = {"xi": self.xi, "V": self.V, "dt": self.dt, "model": self.model}
        return kwargs | ({"terminate_on_violation": False} if self.task == "track" else {})

    def filter_kwargs(self) -> dict[str, float]:
        return {} if self.filter == "cbf" or self.xi_filter is None else {"xi": self.xi_filter}


@dataclass
class _Car:
    """What a filter design needs of a car, for validating a cell without building an env."""

    params: Params
    dt: float
    u_max: float = U_MAX


@dataclass
class Records:
    """Per-episode results; both paths fill these, and :func:`summarize` reduces them."""

    violated: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    steps: NDArray[np.int64]
    active_steps: NDArray[np.int64]
    max_abs_delta: NDArray[np.float64]  # degrees, over the states after each update
    sum_abs_delta: NDArray[np.float64]
    sum_abs_rate: NDArray[np.float64]  # degrees per second, mean over each update
    min_h: NDArray[np.float64]  # over the initial state and every state after
    final_abs_y: NDArray[np.float64]
    sum_tracking_error: NDArray[np.float64]  # |y_R - y_ref| after each update; y_ref = 0 for center

    @classmethod
    def empty(cls, n: int, initial_h: NDArray[np.float64]) -> Records:
        zeros = np.zeros(n)
        return cls(
            np.zeros(n, bool),
            np.zeros(n, bool),
            np.zeros(n, np.int64),
            np.zeros(n, np.int64),
            zeros.copy(),
            zeros.copy(),
            zeros.copy(),
            initial_h.copy(),
            zeros.copy(),
            zeros.copy(),
        )


def make_controller(name: str, dt: float, seed: int) -> Policy:
    """A named controller of :data:`CONTROLLERS`."""
    if name == "linear":
        return LinearController()
    if name == "random":
        return RandomPolicy(U_MAX, seed)
    if name == "limit":
        return ConstantCommand(U_MAX)
    if name == "bangbang":
        return BangBang(U_MAX, max(1, round(BANG_BANG_HALF_PERIOD / dt)))
    raise ValueError(f"controller={name!r}: must be one of {CONTROLLERS} or a model file")


def initial_states(cell: Cell) -> NDArray[np.float64]:
    """The cell's initial states: drawn from its set for the car's true parameters."""
    rng = np.random.default_rng(cell.seed)
    return lane.sample_initial_states(
        cell.init_set, cell.episodes, rng, Params(xi=cell.xi, V=cell.V), U_MAX
    )


def evaluate(cell: Cell, policy: Policy | None = None, path: str = "auto") -> Records:
    """Run the cell's episodes; ``policy`` overrides the named controller (e.g. a PPO model)."""
    from agents import fused

    states = initial_states(cell)
    if path == "auto":
        path = "fused" if policy is None and fused.supports(cell) else "numpy"
    if path == "fused":
        return fused.run(cell, states)
    if path != "numpy":
        raise ValueError(f"path={path!r}: must be 'auto', 'numpy' or 'fused'")
    policy = policy or make_controller(cell.controller, cell.dt, cell.seed)
    return run_numpy(cell, policy, states)


def run_numpy(cell: Cell, policy: Policy, states: NDArray[np.float64]) -> Records:
    """The episodes stepped together through the vector env and the vector filter."""
    env: Any = LaneKeepLagVectorEnv(len(states), autoreset_mode="Disabled", **cell.env_kwargs())
    if cell.filter != "none":
        env = FILTERS[cell.filter](env, sampled=cell.sampled, **cell.filter_kwargs())
    if cell.task == "track":
        env = VectorTrackTask(env, seed=cell.seed)
    obs, info = env.reset(options={"state": states})
    records = Records.empty(len(states), info["h"])
    car = env.unwrapped
    alive = np.ones(len(states), dtype=bool)
    delta = np.degrees(np.arctan(states[:, 2]))
    policy_state = None
    while alive.any():
        action, policy_state = policy.predict(obs, state=policy_state, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        new_delta = np.degrees(np.arctan(car.state[:, 2]))
        _accumulate(records, alive, info, delta, new_delta, cell.dt)
        error = info.get("tracking_error", np.abs(car.state[:, 0]))
        records.sum_tracking_error += np.where(alive, error, 0.0)
        records.final_abs_y[alive] = np.abs(car.state[alive, 0])
        alive &= ~(terminated | truncated)
        delta = new_delta
    return records


def _accumulate(
    r: Records,
    alive: NDArray[np.bool_],
    info: dict[str, Any],
    delta: Any,
    new_delta: Any,
    dt: float,
) -> None:
    r.steps += alive
    r.violated |= alive & info["violation"]
    r.singular |= alive & info.get("singular", False)
    r.active_steps += alive & info.get("filter_active", False)
    abs_delta = np.abs(new_delta)
    r.max_abs_delta = np.where(alive, np.maximum(r.max_abs_delta, abs_delta), r.max_abs_delta)
    r.sum_abs_delta += np.where(alive, abs_delta, 0.0)
    r.sum_abs_rate += np.where(alive, np.abs(new_delta - delta) / dt, 0.0)
    r.min_h = np.where(alive, np.minimum(r.min_h, info["h"]), r.min_h)


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval for a binomial proportion (95% by default)."""
    if trials <= 0:
        raise ValueError(f"trials={trials}: must be positive")
    p = successes / trials
    denominator = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    low = 0.0 if successes == 0 else centre - half  # exact at the ends, where round-off is not
    high = 1.0 if successes == trials else centre + half
    return low, high


def summarize(cell: Cell, r: Records, controller: str | None = None) -> dict[str, Any]:
    """One output row: the cell's settings and its statistics."""
    n, violations = len(r.violated), int(r.violated.sum())
    low, high = wilson_interval(violations, n)
    total_steps = int(r.steps.sum())
    row = {k: v for k, v in dataclasses.asdict(cell).items() if k not in ("xi_filter",)}
    return {
        **row,
        "controller": controller or cell.controller,
        "xi_filter": cell.assumed_xi if cell.filter != "none" else None,
        "violations": violations,
        "violation_rate": violations / n,
        "ci_low": low,
        "ci_high": high,
        "singular_rate": float(r.singular.mean()),
        "max_abs_delta_deg": float(r.max_abs_delta.max()),
        "mean_abs_delta_deg": float(r.sum_abs_delta.sum() / total_steps),
        "mean_abs_steering_rate_deg_s": float(r.sum_abs_rate.sum() / total_steps),
        "filter_active_fraction": float(r.active_steps.sum() / total_steps),
        "min_h": float(r.min_h.min()),
        "mean_final_abs_y": float(r.final_abs_y.mean()),
        "mean_tracking_error": float(r.sum_tracking_error.sum() / total_steps),
    }
