"""An evaluation cell: what `agents.evaluation.evaluate` runs, as one validated value.

A `Cell` fixes a controller, a task, a filter and the car (lag ``xi``, the lag
``xi_filter`` the filter assumes, speed ``V``, control period ``dt``, ``model`` and the plant
options), the road, the initial-state set and the number of episodes; it builds the env's and
the filter's arguments from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from agents.controllers.scripted import make_controller
from agents.rl.tasks import TASKS
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.core.params import Params
from lanekeep_env.envs.settings import EnvSettings, configure
from lanekeep_env.model import lane
from lanekeep_env.model.design import FILTER_CHOICES, FilterDesign, design_filter
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.plant.vehicle import CHANNELS
from lanekeep_env.road.centerline import KAPPA_MAX, Road
from lanekeep_env.road.named import NAMED_ROADS, RADIUS_MAX, ROAD_NAMES, RandomRoads

FILTER_NAMES = FILTER_CHOICES
CACHED = ("_car", "_design")
"""What a cell builds once and keeps beside its fields."""
MAX_EPISODES = 10_000_000
"""The most episodes in a cell: each holds 14 numbers in the fused path, about 1 GiB for 10^7."""
U_MAX = steering_limit(DEFAULT_DELTA_MAX)
"""The steering limit of every cell: the env's default, 45 degrees."""


@dataclass(frozen=True)
class Cell:
    """One evaluation: ``xi_filter=None`` means the filter assumes the car's lag.

    ``controller`` names one of `agents.controllers.scripted.CONTROLLERS` (``linear``, ``random``,
    ``limit[:f]``, ``bangbang[:T]``) or a PPO model ``.zip``, passed to `evaluate`.

    ``road`` names a road of `lanekeep_env.road.named.ROAD_NAMES`; ``radius`` (m) sets the
    named curve's radius (``curve``, ``s-curve``, ``spiral``, ``curve-jump``), or for ``random``
    bounds the curvature at ``1/radius`` (``RandomRoads(kappa_max=1/radius)``: the sharpest
    curve its roads may reach, for which the lane is narrowed; with the default curvature rate
    few roads come near it). ``feedforward`` is what the filter knows of a curved road. On a
    curved road the scripted controllers observe the road (``curvature_preview``), and the
    ``linear`` one adds its curvature feedforward; episode ``i``'s random road is drawn from
    seed ``seed + i``.

    The plant options of `lanekeep_env.plant` are the env's: ``model="dynamic"`` with
    ``tyres`` (``"dry"``, ``"wet"``), ``steer_rate_max`` (rad/s), ``disturbance`` (the amplitude,
    m/s or rad/s, of a ``disturbance_profile`` on ``disturbance_channel``), ``obs_noise`` and
    ``randomize`` (``((name, low, high), ...)``; its cars draw their own initial states). The
    filter keeps ``margin`` (m) of lane free on each side and, with ``true_state``, reads the
    true state instead of the noisy one; ``gamma`` (1/s) replaces its class-K gain. The
    episodes start in the init set of the lane narrowed by the margin (the filter's own set),
    or by ``start_margin`` where given. A randomised car draws its own initial state, in its
    own lane, so ``randomize`` takes no margin. Cells with plant options take the numpy path.

    Attributes:
        controller: a named controller or a PPO model `.zip`.
        filter: `"none"` or a barrier of the registry (`cbf`, `lccbf`, `bscbf`, `hocbf`).
        xi: the car's lag, s (Table I: 0.3).
        xi_filter: the lag the filter assumes, s; None: the car's.
        V: speed, m/s (10).
        dt: control period, s (0.01).
        model: `"linear"` (3), `"kinematic"` (1) or `"dynamic"` (tyres).
        init_set: the initial-state set (`"lccbf"`: S_lc ∩ S~).
        episodes: how many, 1 to 10^7.
        seed: the seed of the initial states (and of episode `i`'s road, `seed + i`).
        sampled: the sampled-data filter (default) or the instantaneous (10)-(11).
        task: `"center"` or `"track"`.
        road: a road of `ROAD_NAMES`; radius: its radius, m (or `1/kappa_max` for `random`).
        feedforward: what the filter knows of a curved road: `full`, `curvature`, `none`.
        tyres: the dynamic model's tyres, `"dry"` or `"wet"`.
        steer_rate_max: a steering-rate limit, rad/s.
        disturbance: a disturbance's amplitude, m/s or rad/s, of `disturbance_profile`
            (`gusts`, `constant`) on `disturbance_channel`.
        obs_noise: observation noise's standard deviations, m, rad and 1.
        randomize: `((name, low, high), ...)` ranges the cars are drawn from.
        margin: lane the filter keeps free on each side, m.
        true_state: the filter reads the true state, not the noisy one.
        gamma: the filter's class-K gain, 1/s (Table I's where None).
        start_margin: the lane narrowing the episodes start in, m; None: `margin`.
    """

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
    road: str = "straight"
    radius: float | None = None
    feedforward: str = "full"
    tyres: str | None = None
    steer_rate_max: float | None = None
    disturbance: float | None = None
    disturbance_profile: str = "gusts"
    disturbance_channel: str = "lateral_velocity"
    obs_noise: float | tuple[float, float, float] | None = None
    randomize: tuple[tuple[str, float, float], ...] = ()
    margin: float = 0.0
    true_state: bool = False
    gamma: float | None = None
    start_margin: float | None = None

    def __post_init__(self) -> None:
        checks.choice("task", self.task, TASKS)
        self._check_plant()
        checks.choice("road", self.road, ROAD_NAMES)
        checks.choice("feedforward", self.feedforward, FEEDFORWARDS)
        if self.road == "straight" and self.feedforward != "full":
            raise ValueError(f"feedforward={self.feedforward!r}: a straight road has none to give")
        if self.radius is not None:
            if self.road == "straight":
                raise ValueError(f"radius={self.radius!r}: a straight road has no radius")
            object.__setattr__(
                self,
                "radius",
                checks.in_range(
                    "radius", self.radius, 1.0 / KAPPA_MAX, RADIUS_MAX, "m", low_open=False
                ),
            )
        checks.choice("filter", self.filter, FILTER_NAMES)
        checks.choice("init_set", self.init_set, lane.INIT_SETS)
        object.__setattr__(
            self, "episodes", checks.integer("episodes", self.episodes, 1, MAX_EPISODES)
        )
        object.__setattr__(self, "seed", checks.integer("seed", self.seed, 0))
        object.__setattr__(self, "sampled", checks.flag("sampled", self.sampled))
        if not isinstance(self.controller, str):
            raise TypeError(f"controller={self.controller!r}: must be a name or a .zip path")
        self._check_xi_filter()
        car = self.car()  # validates xi, V, dt and model as the env does
        self.design()  # validates the margin before the set narrowed by it
        if self.start_margin is not None:  # the same rule as a filter's margin
            design_filter("lccbf", car.params, car.dt, car.u_max, margin=self.start_margin)
        lane.check_init_set(self.init_set, car.course.within(self.starts_within), car.u_max)
        if not self.controller.endswith(".zip"):
            make_controller(self.controller, car.u_max, self.dt, self.seed)

    def __getstate__(self) -> dict[str, Any]:
        """The cell's fields only: its env and design are built again where it is unpickled
        (a Ray worker), not shipped there."""
        return {key: value for key, value in self.__dict__.items() if key not in CACHED}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def _check_plant(self) -> None:
        """The plant's settings are checked by the env; here what only a cell has."""
        if self.filter == "none" and (self.margin or self.true_state or self.gamma is not None):
            raise ValueError(
                f"margin={self.margin!r}, true_state={self.true_state!r}, gamma="
                f"{self.gamma!r}: settings of a filter, and filter='none'"
            )
        object.__setattr__(self, "true_state", checks.flag("true_state", self.true_state))
        if self.model == "dynamic" and self.tyres is None:  # said, so that its row shows it
            object.__setattr__(self, "tyres", "dry")
        checks.choice("disturbance_profile", self.disturbance_profile, ("constant", "gusts"))
        checks.choice("disturbance_channel", self.disturbance_channel, CHANNELS)
        if isinstance(self.obs_noise, (list, np.ndarray)):  # kept hashable, as a tuple
            object.__setattr__(self, "obs_noise", tuple(np.asarray(self.obs_noise).tolist()))
        if not isinstance(self.randomize, tuple) or any(
            not isinstance(r, tuple) or len(r) != 3 for r in self.randomize
        ):
            raise TypeError(f"randomize={self.randomize!r}: must be ((name, low, high), ...)")
        names = [r[0] for r in self.randomize]
        if len(set(names)) < len(names):
            raise ValueError(f"randomize={self.randomize!r}: a name twice")
        if self.randomize and (self.margin or self.start_margin):
            raise ValueError(
                f"margin={self.margin!r}: a randomised car draws its initial state "
                "in its own lane, not in one narrowed by the margin"
            )

    def plant_kwargs(self) -> dict[str, Any]:
        """The env's plant options (``lanekeep_env.plant``) of the cell; empty by default."""
        kwargs: dict[str, Any] = {
            "tyres": self.tyres,
            "steer_rate_max": self.steer_rate_max,
            "obs_noise": self.obs_noise,
        }
        if self.disturbance is not None:
            kwargs["disturbance"] = {
                "amplitude": self.disturbance,
                "profile": self.disturbance_profile,
                "channel": self.disturbance_channel,
            }
        if self.randomize:
            kwargs["randomize"] = {name: (low, high) for name, low, high in self.randomize}
        return {key: value for key, value in kwargs.items() if value is not None}

    @property
    def plain_plant(self) -> bool:
        """No plant option: the car is the filters' model, up to its lag and speed."""
        return self.model != "dynamic" and not self.plant_kwargs()

    def _check_xi_filter(self) -> None:
        if self.xi_filter is None:
            return
        if self.filter in ("none", "cbf"):
            raise ValueError(
                f"xi_filter={self.xi_filter!r}: filter={self.filter!r} assumes no lag of its own"
            )
        Params(xi=checks.real_number("xi_filter", self.xi_filter))  # the lag's range

    @property
    def starts_within(self) -> float:
        """How far (m) the lane the episodes start in is narrowed: the filter's margin, or
        ``start_margin`` where given (to compare margins from the same states)."""
        return self.margin if self.start_margin is None else self.start_margin

    @property
    def assumed_xi(self) -> float:
        return self.xi if self.xi_filter is None else self.xi_filter

    def road_spec(self) -> str | Road | RandomRoads:
        """The env's ``road=``: the named road, with ``radius`` where given."""
        if self.radius is None:
            return self.road
        if self.road == "random":
            return RandomRoads(kappa_max=1.0 / checks.real_number("radius", self.radius))
        return NAMED_ROADS[self.road](radius=self.radius)  # type: ignore[call-arg]

    def env_kwargs(self, preview: tuple[float, ...] | None = None) -> dict[str, Any]:
        """The env's arguments; ``preview`` (m) adds the curvature preview to the observation
        (`agents.evaluation.observation_preview` gives the one a policy takes)."""
        kwargs = {
            "xi": self.xi,
            "V": self.V,
            "dt": self.dt,
            "model": self.model,
            "road": self.road_spec(),
            **self.plant_kwargs(),
        }
        if preview is not None:
            kwargs["curvature_preview"] = preview
        return kwargs | ({"terminate_on_violation": False} if self.task == "track" else {})

    def filter_kwargs(self) -> dict[str, Any]:
        """The filter's own parameters: its lag where it assumes another than the car's, and
        its class-K gain ``gamma`` where given (Table I's 1/s otherwise)."""
        lag = {} if self.filter == "cbf" or self.xi_filter is None else {"xi": self.xi_filter}
        return lag | ({} if self.gamma is None else {"gamma": self.gamma})

    def car(self) -> EnvSettings:
        """The settings of the cell's env, checked as the env checks them: the car's parameters,
        control period, steering limit and time limit, the course, and its initial-state set
        (so that the set the cell draws from is checked). Made once per cell, and no env is
        built: the evaluation reads its course, parameters and limits from these."""
        return self._car

    @cached_property
    def _car(self) -> EnvSettings:
        return configure(**self.env_kwargs(), init_set=self.init_set)

    def design(self) -> FilterDesign | None:
        """The cell's filter, or None for ``filter="none"``: designed once per cell, and the
        one design both paths run (the numpy path hands it to the vector filter)."""
        return self._design

    @cached_property
    def _design(self) -> FilterDesign | None:
        if self.filter == "none":
            return None
        car = self.car()
        return design_filter(
            self.filter,
            car.params,
            car.dt,
            car.u_max,
            sampled=self.sampled,
            overrides=self.filter_kwargs(),
            road_curvature=car.road_curvature,
            feedforward=self.feedforward,
            margin=self.margin,
        )
