"""What an env's arguments make of it, checked once: the settings that the single and the
vector env are both built from (neither builds the other)."""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray

from lanekeep_env import plant
from lanekeep_env.core import checks
from lanekeep_env.core.checks import numeric_array
from lanekeep_env.core.limits import (
    DEFAULT_DELTA_MAX,
    DEFAULT_DT,
    DEFAULT_TIME_LIMIT,
    DELTA_MAX_RANGE,
    DT_RANGE,
    TIME_LIMIT_MAX,
    steering_limit,
)
from lanekeep_env.core.params import Params
from lanekeep_env.envs.course import Course
from lanekeep_env.model import lane
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import RandomRoads

RENDER_MODES = ("human", "rgb_array")
RENDER_MODULES = ("highway_env", "pygame")
"""What drawing imports: the `render` extra."""


@dataclass(frozen=True)
class EnvSettings:
    """An env's validated settings (see [LaneKeepLagEnv][lanekeep_env.envs.env.LaneKeepLagEnv]
    for each one's meaning and unit).

    Attributes:
        params: the car, Table I by default.
        dt: control period, s.
        delta_max: steering limit, rad.
        u_max: `tan(delta_max)` as the action space holds it.
        plant: the plant options.
        time_limit: episode length, s.
        max_steps: steps of an episode.
        terminate_on_violation: whether an episode ends when a corner leaves the lane.
        init_set: the initial-state set of a reset.
        render_mode: None, `"human"` or `"rgb_array"`.
        course: the road and what the env does with it.
        action_space: `Box(-u_max, u_max, (1,))`.
        observation_space: the observation's box.
    """

    params: Params
    dt: float
    delta_max: float
    u_max: float
    plant: plant.Plant
    time_limit: float
    max_steps: int
    terminate_on_violation: bool
    init_set: str
    render_mode: str | None
    course: Course
    action_space: Any  # spaces.Box of float32: typed as the env declares its spaces
    observation_space: Any

    @property
    def model(self) -> str:
        return self.plant.model

    @property
    def road_curvature(self) -> float:
        """The sharpest curvature of the env's roads, 1/m (0 on a straight one)."""
        return self.course.kappa_max

    @property
    def render_fps(self) -> float:
        return 1.0 / self.dt


def configured(owner: str, kwargs: dict[str, Any]) -> EnvSettings:
    """`configure` of ``kwargs``, where a name it does not take gets a TypeError from ``owner``
    with the nearest name it does take (``xii`` for ``xi``), not Python's bare one."""
    checks.known_names(owner, kwargs, {"the arguments": CONFIGURE_NAMES})
    return configure(**kwargs)


def configure(
    *,
    l: float = Params.l,
    l_f: float = Params.l_f,
    l_r: float = Params.l_r,
    w: float = Params.w,
    V: float = Params.V,
    xi: float = Params.xi,
    y_max: float = Params.y_max,
    dt: float = DEFAULT_DT,
    delta_max: float = DEFAULT_DELTA_MAX,
    model: str = "linear",
    time_limit: float = DEFAULT_TIME_LIMIT,
    terminate_on_violation: bool = True,
    init_set: str = "box",
    road: str | Road | RandomRoads = "straight",
    curvature_preview: tuple[float, ...] | None = None,
    tyres: Any = None,
    steer_rate_max: float | None = None,
    disturbance: Any = None,
    obs_noise: Any = None,
    randomize: dict[str, tuple[float, float]] | None = None,
    render_mode: str | None = None,
) -> EnvSettings:
    """The settings of an env with these arguments, each checked: an error names the argument,
    its value and the rule it breaks, before any state exists."""
    p = Params(l=l, l_f=l_f, l_r=l_r, w=w, V=V, xi=xi, y_max=y_max)
    dt = checks.in_range("dt", dt, *DT_RANGE, "s", low_open=False)
    delta_max = checks.in_range("delta_max", delta_max, *DELTA_MAX_RANGE, "rad", False)
    pl = plant.plant_of(model, tyres, steer_rate_max, disturbance, obs_noise, randomize, p)
    time_limit = checks.in_range("time_limit", time_limit, 0.0, TIME_LIMIT_MAX, "s")
    terminate_on_violation = checks.flag("terminate_on_violation", terminate_on_violation)
    init_set = checks.choice("init_set", init_set, lane.INIT_SETS)
    if render_mode is not None:
        checks.choice("render_mode", render_mode, RENDER_MODES)
    max_steps = max(1, round(time_limit / dt))

    u_max = steering_limit(delta_max)
    u_limit = np.float32(u_max)
    action_space = spaces.Box(-u_limit, u_limit, shape=(1,), dtype=np.float32)
    course = Course(road, p, u_max, time_limit, curvature_preview, pl.tyres)
    noisy = pl.obs_noise is not None  # noise can take e's reading beyond u_max
    high = course.observation_bounds(np.finfo(np.float32).max if noisy else u_limit)
    observation_space = spaces.Box(-high, high, dtype=np.float32)
    # not empty, nor a sliver
    lane.check_init_set(init_set, course.narrowed, u_max, pl.tyres)
    _check_ranges(init_set, p, pl, u_max, course)
    return EnvSettings(
        p,
        dt,
        delta_max,
        u_max,
        pl,
        time_limit,
        max_steps,
        terminate_on_violation,
        init_set,
        render_mode,
        course,
        action_space,
        observation_space,
    )


CONFIGURE_NAMES = tuple(inspect.signature(configure).parameters)
"""The arguments `configure` takes, for `configured`'s suggestions."""


def _check_ranges(init_set: str, p: Params, pl: plant.Plant, u_max: float, course: Course) -> None:
    """The plant options run on the straight road only, and a randomised car's set is checked
    at every corner of its ranges (not empty, nor a sliver)."""
    if course.curved:
        if not pl.default:
            raise ValueError(
                f"{', '.join(pl.chosen)}: the plant options run on the straight road only"
            )
        return
    for values in plant.range_corners(pl):
        car, tyres = plant.car_params(pl, p, values)
        lane.check_init_set(init_set, car, u_max, tyres)


def validated_state_of(state: ArrayLike, u_max: float) -> NDArray[np.float64]:
    """`state` as a float64 `(3,)` array, or a `ValueError` saying what is wrong with it
    (shape, finiteness, `|psi| < pi/2`, `|e| <= u_max`); the lane is the env's to check."""
    arr = numeric_array("state", state)
    if arr.shape != (3,):
        raise ValueError(f"state must have shape (3,) as [y_R, psi, e], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"state must be finite, got {arr.tolist()}")
    if not abs(arr[1]) < math.pi / 2:
        raise ValueError(f"state psi={arr[1]}: must satisfy |psi| < pi/2 (along the lane)")
    if abs(arr[2]) > u_max:
        raise ValueError(f"state e={arr[2]}: must satisfy |e| <= u_max={u_max}")
    return arr
