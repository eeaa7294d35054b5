"""An evaluation cell: what `agents.evaluation.evaluate` runs, as one validated value.

A `Cell` fixes a controller, a task, a filter and the car (lag ``xi``, the lag
``xi_filter`` the filter assumes, speed ``V``, its dimensions, control period ``dt``, ``model``
and the plant options of `agents.evaluation.plant_options`), the road, the initial-state set and
the number of episodes; it builds the env's and the filter's arguments from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

from agents.controllers.specs import check_controller
from agents.evaluation import plant_options, roads
from agents.evaluation.roads import RoadSpec
from agents.rl.tasks import TASKS
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, RATE_MAX, steering_limit
from lanekeep_env.core.params import MODEL_FIELDS, Params
from lanekeep_env.envs.settings import EnvSettings, configure
from lanekeep_env.model import lane
from lanekeep_env.model.design import FILTER_CHOICES, FILTER_MODELS, FilterDesign, design_filter
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.model.vehicle import TYRES, Tyres
from lanekeep_env.road.centerline import KAPPA_MAX
from lanekeep_env.road.named import NAMED_ROADS, RADIUS_MAX, RandomRoads
from wrappers.arguments import check_preview_for

FILTER_NAMES = FILTER_CHOICES
CACHED = ("_car", "_design")
"""What a cell builds once and keeps beside its fields."""
MAX_EPISODES = 10_000_000
"""The most episodes in a cell: each holds 14 numbers in the fused path, about 1 GiB for 10^7."""
U_MAX = steering_limit(DEFAULT_DELTA_MAX)
"""The steering limit of every cell: the env's default, 45 degrees."""
CAR_PARAMETERS = tuple(name for name in MODEL_FIELDS if name not in ("xi", "V"))
"""The car's parameters a cell takes by name besides its lag and speed (``l``, ``l_f``,
``l_r``, ``w``, ``y_max``): the env's own keyword arguments, checked by the env's rules."""


@dataclass(frozen=True)
class Cell:
    """One evaluation: ``xi_filter=None`` means the filter assumes the car's lag.

    ``controller`` names one of `agents.controllers.scripted.CONTROLLERS` (``linear``, ``random``,
    ``limit[:f]``, ``bangbang[:T]``), a PPO model ``.zip``, a class of one's own as
    ``"module:Class"``, or is an object with stable-baselines3's ``predict``
    (`agents.evaluation.policies` says how each is built and run).

    The car is the env's: ``xi``, ``V`` and the parameters of `CAR_PARAMETERS` (``l``, ``l_f``,
    ``l_r``, ``w``, ``y_max``) are checked by the env's own rules, the episodes start in the
    set of that car and the filter is designed for it.

    ``road`` names a road of `lanekeep_env.road.named.ROAD_NAMES`, or is a ``Road``, a
    ``RandomRoads`` or the JSON form of either (`lanekeep_env.road.to_json`, kept as the road
    object: a cell given the form equals one given the road); ``radius`` (m) sets the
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
        controller: a named controller, a PPO model `.zip`, `"module:Class"` or a policy.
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
        road: a road of `ROAD_NAMES`, a `Road` or a `RandomRoads`; radius: a named road's
            radius, m (or `1/kappa_max` for `random`).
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
        filter_model: the model the filter is designed on: `"linear"` (3) or `"dynamic"`
            (the tyre model, `lanekeep_env.model.tyre_lane`; LCCBF and BSCBF, on a car of
            `model="dynamic"`).
        filter_tyres: the tyres of the dynamic filter's model, `"dry"` or `"wet"`; None: the
            car's.
        V_filter: the speed the filter assumes, m/s; None: the car's.
        instants: None, or the every-instant filter's count of instants a hold
            (`lanekeep_env.model.every_instant`; sampled, model (3); on a curved road with
            `preview`; the numpy path).
        disturbance_bound: the disturbance the every-instant filter withstands, on the cell's
            `disturbance_channel` (m/s or rad/s); None: none (LCCBF and the lag-free CBF, with
            `instants`).
        filter_steer_rate_max: the steering-rate limit the every-instant filter respects,
            rad/s (`lanekeep_env.model.rate_limit`); None: none (with `instants`; not for the
            lag-free CBF).
        issf_epsilon: `eps_0` of the every-instant filter's input-to-state-safe term, for the
            cell's disturbance of a bound the filter is not given (`lanekeep_env.model.issf`);
            None: none. `issf_lambda`: its `lam` (0: constant).
        preview: how far ahead (s) the every-instant filter on a curved road previews the
            curvature (`lanekeep_env.model.preview`); None: none (with `instants`, which need
            it on a curved road).
        rate_invariant: with `filter_steer_rate_max`, the rate-aware filter also keeps the
            state in its proven invariant set (`lanekeep_env.model.rate_invariant`); False:
            not.
        l: wheelbase, m (Table I: 2.7).
        l_f: front overhang, m (0.9).
        l_r: rear overhang, m (0.7).
        w: the car's width, m (1.8).
        y_max: the lane's half-width, m (1.75).
    """

    controller: Any = "linear"  # str | Policy; Any while callers read it as a str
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
    road: RoadSpec = "straight"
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
    filter_model: str = "linear"
    filter_tyres: str | None = None
    V_filter: float | None = None
    instants: int | None = None
    disturbance_bound: float | None = None
    filter_steer_rate_max: float | None = None
    issf_epsilon: float | None = None
    issf_lambda: float = 0.0
    preview: float | None = None
    rate_invariant: bool = False
    l: float = Params.l
    l_f: float = Params.l_f
    l_r: float = Params.l_r
    w: float = Params.w
    y_max: float = Params.y_max

    def __post_init__(self) -> None:
        checks.choice("task", self.task, TASKS)
        plant_options.check_plant(self)
        self._check_road()
        checks.choice("filter", self.filter, FILTER_NAMES)
        checks.choice("init_set", self.init_set, lane.INIT_SETS)
        object.__setattr__(
            self, "episodes", checks.integer("episodes", self.episodes, 1, MAX_EPISODES)
        )
        object.__setattr__(self, "seed", checks.integer("seed", self.seed, 0))
        object.__setattr__(self, "sampled", checks.flag("sampled", self.sampled))
        self._check_xi_filter()
        self._check_filter_model()
        car = self.car()  # validates the car's parameters, dt and model as the env does
        design = self.design()  # validates the margin before the set narrowed by it
        if design is not None:  # as the wrappers check it, for the cell's road
            check_preview_for("Cell", design, car)
        if self.start_margin is not None:  # the same rule as a filter's margin
            design_filter("lccbf", car.params, car.dt, car.u_max, margin=self.start_margin)
        lane.check_init_set(self.init_set, car.course.within(self.starts_within), car.u_max)
        check_controller(self.controller, car.u_max, self.dt, self.seed)

    def __getstate__(self) -> dict[str, Any]:
        """The cell's fields only: its env and design are built again where it is unpickled
        (a Ray worker), not shipped there."""
        return {key: value for key, value in self.__dict__.items() if key not in CACHED}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    def _check_road(self) -> None:
        """A named road, a road object or its JSON form (kept as the object); a radius for a
        named curve only, and a feedforward for a curved road only."""
        object.__setattr__(self, "road", roads.cell_road(self.road))
        checks.choice("feedforward", self.feedforward, FEEDFORWARDS)
        if not roads.is_curved(self.road) and self.feedforward != "full":
            raise ValueError(f"feedforward={self.feedforward!r}: a straight road has none to give")
        if self.radius is None:
            return
        if not isinstance(self.road, str):
            raise ValueError(f"radius={self.radius!r}: a road object has its own curvature")
        if self.road == "straight":
            raise ValueError(f"radius={self.radius!r}: a straight road has no radius")
        radius = checks.in_range(
            "radius", self.radius, 1.0 / KAPPA_MAX, RADIUS_MAX, "m", low_open=False
        )
        object.__setattr__(self, "radius", radius)

    def plant_kwargs(self) -> dict[str, Any]:
        """The env's plant options (``lanekeep_env.plant``) of the cell; empty by default."""
        return plant_options.plant_kwargs(self)

    def _check_xi_filter(self) -> None:
        if self.xi_filter is None:
            return
        if self.filter in ("none", "cbf"):
            raise ValueError(
                f"xi_filter={self.xi_filter!r}: filter={self.filter!r} assumes no lag of its own"
            )
        Params(xi=checks.real_number("xi_filter", self.xi_filter))  # the lag's range

    def _check_filter_model(self) -> None:
        checks.choice("filter_model", self.filter_model, FILTER_MODELS)
        if self.filter_tyres is not None:
            checks.choice("filter_tyres", self.filter_tyres, tuple(TYRES))
        dynamic = self.filter_model == "dynamic"
        if dynamic and (self.filter == "none" or self.model != "dynamic"):
            raise ValueError(
                "filter_model='dynamic': a filter designed on the tyre model, for a car of "
                f"model='dynamic' (here filter={self.filter!r}, model={self.model!r})"
            )
        if self.filter_tyres is not None and not dynamic:
            raise ValueError(f"filter_tyres={self.filter_tyres!r} needs filter_model='dynamic'")
        for name in (
            "instants",
            "disturbance_bound",
            "filter_steer_rate_max",
            "issf_epsilon",
            "preview",
        ):
            if getattr(self, name) is not None and self.filter == "none":
                raise ValueError(f"{name}={getattr(self, name)!r}: filter='none' takes none")
        if self.issf_lambda != 0.0 and self.filter == "none":
            raise ValueError(f"issf_lambda={self.issf_lambda!r}: filter='none' takes none")
        if self.rate_invariant is not False and self.filter == "none":
            raise ValueError(f"rate_invariant={self.rate_invariant!r}: filter='none' takes none")
        self._check_filter_rate()
        if self.V_filter is not None:
            if self.filter == "none":
                raise ValueError(f"V_filter={self.V_filter!r}: filter='none' assumes nothing")
            Params(V=checks.real_number("V_filter", self.V_filter))  # the speed's range

    def filter_tyre_model(self) -> Tyres | None:
        """The tyres of the filter's model: None on model (3), else its own or the car's."""
        if self.filter_model != "dynamic":
            return None
        return TYRES[self.filter_tyres or self.tyres or "dry"]

    @property
    def starts_within(self) -> float:
        """How far (m) the lane the episodes start in is narrowed: the filter's margin, or
        ``start_margin`` where given (to compare margins from the same states)."""
        return self.margin if self.start_margin is None else self.start_margin

    @property
    def assumed_xi(self) -> float:
        return self.xi if self.xi_filter is None else self.xi_filter

    def road_spec(self) -> RoadSpec:
        """The env's ``road=``: the road object, or the named road with ``radius`` where given."""
        if self.radius is None or not isinstance(self.road, str):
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
            **{name: getattr(self, name) for name in CAR_PARAMETERS},
            "road": self.road_spec(),
            **self.plant_kwargs(),
        }
        if preview is not None:
            kwargs["curvature_preview"] = preview
        return kwargs | ({"terminate_on_violation": False} if self.task == "track" else {})

    def filter_kwargs(self) -> dict[str, Any]:
        """The filter's own parameters: its lag and speed where it assumes others than the
        car's, and its class-K gain ``gamma`` where given (Table I's 1/s otherwise)."""
        lag = {} if self.filter == "cbf" or self.xi_filter is None else {"xi": self.xi_filter}
        speed = {} if self.V_filter is None else {"V": self.V_filter}
        return lag | speed | ({} if self.gamma is None else {"gamma": self.gamma})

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
            tyres=self.filter_tyre_model(),
            instants=self.instants,
            steer_rate_max=self.filter_steer_rate_max,
            issf_epsilon=self.issf_epsilon,
            issf_lambda=self.issf_lambda,
            preview=self.preview,
            rate_invariant=self.rate_invariant,
            **self._gust(),
        )

    def _check_filter_rate(self) -> None:
        """`filter_steer_rate_max` in its range, and no faster than the car's motor (the limit
        would bind, and the car would not be the filter's model)."""
        rate = self.filter_steer_rate_max
        if rate is None:
            return
        rate = checks.in_range("filter_steer_rate_max", rate, 0.0, RATE_MAX, "rad/s")
        if self.steer_rate_max is not None and rate > self.steer_rate_max:
            raise ValueError(
                f"filter_steer_rate_max={rate} is faster than the car's "
                f"steer_rate_max={self.steer_rate_max}"
            )

    def _gust(self) -> dict[str, Any]:
        """The filter's disturbance bound, or its input-to-state-safe term, on the cell's
        channel; none by default."""
        bound = self.disturbance_bound
        given: dict[str, Any] = {} if bound is None else {"disturbance_bound": bound}
        if bound or self.issf_epsilon is not None:
            given["disturbance_channel"] = self.disturbance_channel
        return given
