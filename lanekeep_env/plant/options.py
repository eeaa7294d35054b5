"""Plant options: the car that drives, where it is not the filters' model (3).

Each option is off by default, so that ``LaneKeepLag-v0`` is unchanged; the filters keep their
kinematic design model whatever the car does.

* ``model="dynamic"``: the dynamic single-track model with linear tyres
  (`lanekeep_env.model.vehicle`), ``tyres="dry"`` (default), ``"wet"`` or a
  `Tyres`.
* ``steer_rate_max`` (rad/s): the steering motor turns the wheels at most this fast, on top of
  the lag: ``|d delta/dt| <= steer_rate_max``, that is ``|de/dt| <= steer_rate_max (1 + e^2)``.
* ``disturbance``: a `Disturbance` added to ``dy_R/dt`` or ``dpsi/dt``.
* ``obs_noise``: Gaussian noise on the observation, one standard deviation per component.
* ``randomize``: ranges ``{name: (low, high)}`` of `RANDOMIZABLE`, drawn uniformly at
  every reset with the env's generator; ``reset(options={"params": {...}})`` sets them.

Propagation (`lanekeep_env.plant.motion`): exact for model (3) and the dynamic model with a
disturbance held over the period (a matrix exponential); in substeps where a rate limit binds or
the kinematic model's ``V sin(psi)`` enters.

Randomness: gusts and noise are drawn with the env's ``np_random`` (in the vector env, each car's
own generator) at fixed points of the episode, so that a seed fixes the trajectory, and N single
envs agree with the vector env: per car, the parameters, the initial state, the first gust and
the first `NOISE_CHUNK` noise vectors at reset; then a gust every ``gust_period`` and a
chunk of noise every `NOISE_CHUNK` steps.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections import namedtuple
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import checks
from lanekeep_env.core.limits import DISTURBANCE_MAX, RATE_MAX
from lanekeep_env.core.params import MIN_LAG, Params, ParamsRecord
from lanekeep_env.model import vehicle
from lanekeep_env.model.vehicle import CHANNELS, CRITICAL_SHARE, Tyres, tyres_of

Array = NDArray[np.float64]
MODELS = ("linear", "kinematic", "dynamic")
NOISE_CHUNK = 100
"""Noise vectors drawn at once per car: a vector env of 10^4 cars draws them in one Python loop
per chunk instead of one per step."""
RANDOMIZABLE = ("xi", "V", "l", "C_f", "C_r")
"""What ``randomize`` and ``reset(options={"params": ...})`` may vary: the lag, the speed, the
wheelbase and (the dynamic model) the cornering stiffnesses."""
NOISE_MAX = 10.0


@dataclass(frozen=True)
class Disturbance:
    """A bounded lateral disturbance: ``amplitude`` (m/s or rad/s) on ``channel``
    (`CHANNELS`), with ``profile`` ``"constant"`` (``amplitude``
    itself, either sign), ``"gusts"`` (a value drawn uniformly from ``[-amplitude, amplitude]``
    and held for ``gust_period`` s, rounded to a whole number of control periods, at least one)
    or a function of the time ``t`` (s; a float in the single env, an ``(N,)`` array in the
    vector env) whose values must be real numbers within ``amplitude``. The value at the start
    of each control period is held over it."""

    amplitude: float
    channel: str = "lateral_velocity"
    profile: str | Callable[[Any], Any] = "constant"
    gust_period: float = 1.0

    def __post_init__(self) -> None:
        constant = self.profile == "constant"  # a sign of its own; the others' bound is >= 0
        amplitude = checks.in_range(
            "disturbance amplitude",
            self.amplitude,
            -DISTURBANCE_MAX if constant else 0.0,
            DISTURBANCE_MAX,
            low_open=False,
        )
        object.__setattr__(self, "amplitude", amplitude)
        checks.choice("disturbance channel", self.channel, CHANNELS)
        if not callable(self.profile):
            checks.choice("disturbance profile", self.profile, ("constant", "gusts"))
        period = checks.in_range("disturbance gust_period", self.gust_period, 0.0, 1e3, "s")
        object.__setattr__(self, "gust_period", period)


@dataclass(frozen=True)
class Plant:
    """The validated plant options of an env (see the module docstring)."""

    model: str = "linear"
    tyres: Tyres | None = None
    steer_rate_max: float | None = None
    disturbance: Disturbance | None = None
    obs_noise: tuple[float, float, float] | None = None
    randomize: tuple[tuple[str, float, float], ...] = ()

    @property
    def default(self) -> bool:
        """No option: the env's own exact propagation of models (3) and (1)."""
        return self == Plant(model=self.model) and self.model != "dynamic"

    @property
    def chosen(self) -> list[str]:
        """The options set, by name."""
        names = [f.name for f in dataclasses.fields(self) if f.name not in ("model", "tyres")]
        chosen = [name for name in names if getattr(self, name) not in (None, ())]
        return (["model='dynamic'"] if self.model == "dynamic" else []) + chosen


def plant_of(
    model: str,
    tyres: object,
    steer_rate_max: object,
    disturbance: object,
    obs_noise: object,
    randomize: object,
    p: Params,
) -> Plant:
    """The env's plant arguments validated, each error naming its argument."""
    model = checks.choice("model", model, MODELS)
    if tyres is not None and model != "dynamic":
        raise ValueError(f"tyres={tyres!r}: only the dynamic model has tyres (model='dynamic')")
    car_tyres = tyres_of(tyres) if model == "dynamic" else None
    if steer_rate_max is not None:
        steer_rate_max = checks.in_range("steer_rate_max", steer_rate_max, 0.0, RATE_MAX, "rad/s")
    rate = None if steer_rate_max is None else float(steer_rate_max)
    plant = Plant(
        model,
        car_tyres,
        rate,
        _disturbance_of(disturbance),
        _noise_of(obs_noise),
        _ranges_of(randomize, model),
    )
    for values in range_corners(plant) + oversteer_worst(plant, p):  # every car of the box
        car_params(plant, p, values)
    return plant


def _disturbance_of(value: object) -> Disturbance | None:
    """None, a number (a constant lateral velocity, m/s), a dict of `Disturbance`'s
    fields, or a Disturbance."""
    if value is None or isinstance(value, Disturbance):
        return value
    if isinstance(value, Mapping):
        fields = _fields_of("disturbance", value, Disturbance)
        if "amplitude" not in fields:
            raise TypeError(f"disturbance={dict(value)!r}: needs an 'amplitude'")
        return Disturbance(**fields)
    return Disturbance(checks.real_number("disturbance", value))


def _fields_of(name: str, value: Mapping[str, Any], cls: type) -> dict[str, Any]:
    """``value`` as keyword arguments of the dataclass ``cls``, or a TypeError naming the key."""
    given = checks.mapping(name, value)
    known = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise TypeError(f"{name}: unknown keys {unknown}; known are {known}")
    return given


def _noise_of(value: object) -> tuple[float, float, float] | None:
    """Standard deviations of ``(y_R [m], psi [rad], e [1])``: one number for all, or three."""
    if value is None:
        return None
    arr = checks.numeric_array("obs_noise", value)  # type: ignore[arg-type]
    if arr.shape not in ((), (3,)):
        raise ValueError(f"obs_noise={value!r}: one standard deviation, or three (y_R, psi, e)")
    sigmas = np.broadcast_to(arr, (3,)).tolist()
    for sigma in sigmas:
        checks.in_range("obs_noise", sigma, 0.0, NOISE_MAX, low_open=False)
    return None if not any(sigmas) else (sigmas[0], sigmas[1], sigmas[2])


def _ranges_of(value: object, model: str) -> tuple[tuple[str, float, float], ...]:
    ranges = checks.mapping("randomize", value)
    out = []
    for name, bounds in ranges.items():
        _check_name(name, model, "randomize")
        if isinstance(bounds, (str, bytes)) or np.shape(bounds) != (2,):  # type: ignore[call-overload]
            raise ValueError(f"randomize[{name!r}]={bounds!r}: must be a (low, high) pair")
        low, high = (checks.real_number(f"randomize[{name!r}]", b) for b in bounds)  # type: ignore[attr-defined]
        if not low <= high:
            raise ValueError(f"randomize[{name!r}]={bounds!r}: needs low <= high")
        if name == "xi" and low < MIN_LAG:  # a lag in (0, MIN_LAG) is no car's
            raise ValueError(f"randomize['xi']={bounds!r}: a drawn lag must be >= {MIN_LAG:g} s")
        out.append((name, low, high))
    return tuple(sorted(out, key=lambda r: RANDOMIZABLE.index(r[0])))


def _check_name(name: str, model: str, where: str) -> None:
    checks.choice(f"{where} name", name, RANDOMIZABLE)
    if name in ("C_f", "C_r") and model != "dynamic":
        raise ValueError(f"{where}[{name!r}]: only the dynamic model has tyres")


def range_corners(plant: Plant) -> list[dict[str, float]]:
    """Every corner of the plant's ranges, as the values of a reset's ``params``."""
    ends: list[dict[str, float]] = [{}]
    for name, low, high in plant.randomize:
        ends = [{**e, name: v} for e in ends for v in (low, high)]
    return ends


def oversteer_worst(plant: Plant, p: Params) -> list[dict[str, float]]:
    """The cars of the ranges nearest to running away, one per corner of ``(V, C_f, C_r)``:
    if these pass the critical-speed check of `car_params`, every car of the box does.

    With ``s = CRITICAL_SHARE`` and ``a = l - b``, a car is refused where
    ``V >= s V_crit``, that is where ``g = s^2 l^2 C_f C_r - m V^2 (a C_f - b C_r) <= 0``
    (an understeering car, ``a C_f <= b C_r``, has ``g > 0``). For a fixed ``l``, ``g`` is
    affine in each of ``V^2``, ``C_f`` and ``C_r`` separately, so its minimum over their box
    lies at a corner; at each corner ``g`` is a convex quadratic in ``l``, smallest at
    ``l* = m V^2 / (2 s^2 C_r)`` clipped to the range of ``l``. The critical speed itself is
    not monotone in ``l`` (lowest at ``l = 4b`` for equal stiffnesses), which is why the
    corners of the ranges alone do not settle it."""
    if plant.tyres is None or not plant.randomize:
        return []
    ranges = {name: (low, high) for name, low, high in plant.randomize}
    fixed = {"V": p.V, "l": p.l, "C_f": plant.tyres.C_f, "C_r": plant.tyres.C_r}
    low_l, high_l = ranges.get("l", (p.l, p.l))
    worst = []
    for V, C_f, C_r in itertools.product(*(ranges.get(k, (fixed[k],) * 2) for k in CORNER_KEYS)):
        vertex = plant.tyres.mass * V * V / (2.0 * CRITICAL_SHARE**2 * C_r)
        car = {"V": V, "C_f": C_f, "C_r": C_r, "l": min(max(vertex, low_l), high_l)}
        worst.append({name: value for name, value in car.items() if name in ranges})
    return worst


CORNER_KEYS = ("V", "C_f", "C_r")


def car_params(plant: Plant, p: Params, values: Mapping[str, float]) -> tuple[Params, Tyres | None]:
    """The car of an episode: ``p`` and the plant's tyres with ``values`` put in, validated
    (a TypeError or ValueError naming the parameter)."""
    for name in values:
        _check_name(name, plant.model, "params")
    model_values = {k: v for k, v in values.items() if k not in ("C_f", "C_r")}
    car = dataclasses.replace(p, **model_values) if model_values else p
    tyres = plant.tyres
    if tyres is not None:
        tyre_values = {k: v for k, v in values.items() if k in ("C_f", "C_r")}
        tyres = dataclasses.replace(tyres, **tyre_values) if tyre_values else tyres
        if not tyres.cg_to_rear < car.l:
            raise ValueError(
                f"cg_to_rear={tyres.cg_to_rear}: must be < l={car.l}, the centre "
                "of gravity between the axles"
            )
        limit, speed = vehicle.critical_speed(car, tyres), car.V
        if speed >= CRITICAL_SHARE * limit:
            raise ValueError(
                f"V={speed}: this car oversteers, and from {CRITICAL_SHARE:.0%} of "
                f"its critical speed, {limit:.3g} m/s, on (l={car.l:.4g}, "
                f"C_f={tyres.C_f:g}, C_r={tyres.C_r:g}) its steady cornering runs "
                "away"
            )
    if plant.steer_rate_max is not None and car.xi == 0:
        raise ValueError(
            "steer_rate_max: a rate limit acts on the lagged steering, and xi=0 "
            "has none (give xi > 0)"
        )
    return car, tyres


TyresRecord: Any = namedtuple(  # type: ignore[misc]  # its fields follow Tyres
    "TyresRecord", [field.name for field in dataclasses.fields(Tyres)]
)


def stacked(cars: Sequence[Any]) -> Any:
    """The `ParamsRecord` (or a record of `Tyres`) of
    several cars: an ``(N,)`` array in each field, for the elementwise math of a batch."""
    if isinstance(cars[0], Tyres):
        names: list[str] = list(TyresRecord._fields)
        return TyresRecord(*(np.array([getattr(c, name) for c in cars]) for name in names))
    names = [field.name for field in dataclasses.fields(Params)]
    columns = [np.array([getattr(c, name) for c in cars]) for name in names]
    derived = [
        tuple(np.array(x) for x in zip(*(getattr(c, name) for c in cars), strict=True))
        for name in ("lane_cbf_coefficients", "box_extent")
    ]
    return ParamsRecord(*columns, *derived)


def with_rows(record: Any, rows: NDArray[np.intp], new: Any) -> Any:
    """A `stacked` record with the cars ``rows`` taking ``new``'s values."""

    def put(old: Any, value: Any) -> Any:
        if isinstance(old, tuple):
            return tuple(put(o, v) for o, v in zip(old, value, strict=True))
        old = old.copy()
        old[rows] = value
        return old

    return type(record)(*(put(o, v) for o, v in zip(record, new, strict=True)))
