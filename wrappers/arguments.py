"""What a filter wrapper is given, checked: its keyword arguments, a design made beforehand,
and the tyres of a filter designed on the dynamic model. Shared by the single-env filters
(`wrappers.filters`) and the vector ones (`wrappers.vector`)."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from lanekeep_env.core import checks
from lanekeep_env.model import design_json
from lanekeep_env.model.design import FILTER_MODELS, RULES, FilterDesign
from lanekeep_env.model.every_instant_checks import check_road_margins
from lanekeep_env.model.preview import check_preview_road
from lanekeep_env.model.vehicle import CHANNELS, TYRE_RANGES, Tyres, tyres_of


def given_type(design: object, owner: str) -> FilterDesign:
    """``design`` if it is a `FilterDesign` (its JSON form turned into one), else a TypeError."""
    if isinstance(design, Mapping):
        design = design_json.from_json(design)
    if not isinstance(design, FilterDesign):
        raise TypeError(
            f"{owner}: design={design!r} must be a FilterDesign (design_filter) or its JSON form"
        )
    return design


OPTIONS = (
    "sampled",
    "feedforward",
    "margin",
    "true_state",
    "follow_car",
    "model",
    "tyres",
    "instants",
    "disturbance_bound",
    "disturbance_channel",
    "steer_rate_max",
    "issf_epsilon",
    "issf_lambda",
    "preview",
    "rate_invariant",
    "design",
)
"""The keyword options of a filter beside its gains and model symbols."""


def check_arguments(owner: str, barrier: str, params: dict[str, Any], options: tuple) -> None:
    """A TypeError for a name in ``params`` that is none of the filter's gains, model symbols
    or ``options``, with the nearest as a suggestion (a typo of ``margin`` lands in ``params``)."""
    tyre_fields = sorted(set(params) & set(TYRE_RANGES))
    if tyre_fields:
        raise TypeError(
            f"{owner}: {', '.join(tyre_fields)} belong to the tyres: give "
            f"model='dynamic', tyres={{'{tyre_fields[0]}': ...}}"
        )
    rule = RULES[barrier]
    groups = {"the options": options, "the gains": rule.gains, "model symbols": rule.model_fields}
    checks.known_names(owner, params, groups)


def options_given(
    follow_car: bool | None,
    params: dict[str, Any],
    model: str,
    tyres: object,
    sampled: object = True,
    feedforward: object = "full",
    margin: object = 0.0,
    instants: object = None,
    disturbance_bound: object = 0.0,
    disturbance_channel: object = None,
    steer_rate_max: object = None,
    issf_epsilon: object = None,
    issf_lambda: object = 0.0,
    preview: object = None,
    rate_invariant: object = False,
) -> dict[str, bool]:
    """Which of a wrapper's design options were given off their defaults, for `given_design`
    (a design holds them all); ``follow_car`` None where the wrapper has none (a vector one)."""
    return {
        "sampled": sampled is not True,
        "feedforward": feedforward != "full",
        "margin": bool(margin),
        **({} if follow_car is None else {"follow_car": follow_car}),
        "params": bool(params),
        "model": model != "linear" or tyres is not None,
        "instants": instants is not None,
        "disturbance_bound": bool(disturbance_bound),
        "disturbance_channel": disturbance_channel is not None,
        "steer_rate_max": steer_rate_max is not None,
        "issf_epsilon": issf_epsilon is not None,
        "issf_lambda": bool(issf_lambda),
        "preview": preview is not None,
        "rate_invariant": not (isinstance(rate_invariant, bool | np.bool_) and not rate_invariant),
    }


def given_design(
    design: object, owner: str, barrier: str, car: Any, given: dict[str, bool]
) -> FilterDesign:
    """``design`` checked for the filter ``owner`` on ``barrier`` for the env ``car`` (its
    control period and steering limit): a TypeError or ValueError naming what does not fit, or
    what of ``given`` (the wrapper's other design arguments) was given beside it."""
    dt, u_max = car.dt, car.u_max
    design = given_type(design, owner)
    both = [name for name, set_too in given.items() if set_too]
    if both:
        raise TypeError(f"{owner}: design= holds {', '.join(both)} already; give one or the other")
    if design.barrier != barrier:
        raise ValueError(f"{owner}: design is for barrier {design.barrier!r}, not {barrier!r}")
    lane = car.course.narrowed.y_max  # the lane narrowed for the env's road
    if design.params.y_max > lane:
        raise ValueError(
            f"{owner}: design keeps a lane of y_max={design.params.y_max:.4g} m, wider than "
            f"this road's lane narrowed for its curvature ({lane:.4g} m): design it with "
            f"road_curvature={car.road_curvature:g}"
        )
    if design.preview is not None and not car.course.curved:
        raise ValueError(
            f"{owner}: design has preview={design.preview}, and this env's road is straight: "
            "give a design without one"
        )
    if design.instants is not None and design.preview is None and car.course.curved:
        raise ValueError(
            f"{owner}: design has instants={design.instants} and no preview=, so it predicts a "
            "straight road; design it with road_curvature= and preview= for this curved one"
        )
    if design.tyres is not None:
        filter_tyres(owner, "dynamic", design.tyres, car)  # the car has a chassis to read
    if design.hold not in (None, dt) or design.u_max != u_max:
        raise ValueError(
            f"{owner}: design is for hold={design.hold} s and u_max="
            f"{design.u_max}; the car has dt={dt} s and u_max={u_max}"
        )
    return design


def filter_tyres(owner: str, model: str, tyres: object, car: Any) -> Tyres | None:
    """The tyres of the filter's model: None for ``model="linear"``, else ``tyres`` (the
    car's by default); a ValueError where the env's car has no chassis for the filter to read,
    or ``tyres`` come without ``model="dynamic"``."""
    try:
        checks.choice("model", model, FILTER_MODELS)
    except (TypeError, ValueError) as error:
        raise type(error)(f"{owner}: {error} (the models the filter can be designed on)") from None
    if model == "linear":
        if tyres is not None:
            raise ValueError(f"{owner}: tyres={tyres!r} needs model='dynamic'")
        return None
    fleet = car.fleet
    if fleet is None or fleet.plant.tyres is None:
        raise ValueError(
            f"{owner}: model='dynamic' reads the chassis (v, r), which this env's car "
            f"(model={car.model!r}) does not have: make the env with model='dynamic'"
        )
    return fleet.plant.tyres if tyres is None else tyres_of(tyres)


def chassis_of(car: Any) -> Any:
    """The chassis ``(v, r)`` of the env's cars, ``(N, 2)``, which a tyre-model filter reads;
    `filter_tyres` made sure the car has one."""
    fleet = car.fleet
    if fleet is None:
        raise ValueError("this env's car has no chassis: make it with model='dynamic'")
    return fleet.chassis


def tyres_argument(tyres: object) -> object:
    """``tyres`` as the spec records it: a `Tyres` as the dict of its fields (JSON)."""
    return dataclasses.asdict(tyres) if isinstance(tyres, Tyres) else tyres


def channel_of(channel: str | None, car: Any) -> str:
    """The channel of a filter's disturbance bound: ``channel``, or where None the channel of
    the car's own disturbance (the lateral velocity where it has none)."""
    if channel is not None:
        return channel
    disturbance = car.plant.disturbance
    return CHANNELS[0] if disturbance is None else str(disturbance.channel)


def check_rate_for(owner: str, design: FilterDesign, car: Any) -> None:
    """A ValueError where the design respects a steering-rate limit faster than the car's
    motor: its commands would ask more than the motor gives, the limit would bind, and the car
    would not be the filter's model."""
    limit = car.plant.steer_rate_max
    if design.rate is not None and limit is not None and design.rate > limit:
        raise ValueError(
            f"{owner}: steer_rate_max={design.rate} is faster than the car's motor "
            f"(steer_rate_max={limit}); give the car's limit or a slower one"
        )


def singular_message(owner: str, design: FilterDesign, car: Any, row: int | None) -> str:
    """The warning of a filter's first singular update: what bounded the commands (the steering
    limit, and the rate box where the filter has one) and the car's state, with its chassis
    ``(v, r)`` for a filter designed on the tyre model; ``row``: the vector env's car."""
    state = car.state if row is None else car.state[row]
    read = np.asarray(state).tolist()
    if design.tyres is not None:
        chassis = chassis_of(car)
        read += np.asarray(chassis[0] if row is None else chassis[row]).tolist()
    box = "the steering limit" + (" and the rate box" if design.rate is not None else "")
    where = f"at state {read}" if row is None else f"(env {row}, state {read})"
    return (
        f"{owner}: no command within {box} meets the filter's conditions {where}; sending "
        "the filter's fallback (the saturated command; with instants=, the one-step filter's), "
        f"and info['singular'] is True{'' if row is None else ' there'}"
    )


class UncoveredCarWarning(UserWarning):
    """A filter option whose proof is about the filter's own model, on a car that is not it."""


def warn_uncovered_car(owner: str, design: FilterDesign, car: Any, true_state: bool) -> None:
    """An `UncoveredCarWarning` where ``design`` has ``rate_invariant=True`` and the env's car is
    not the filter's model (3): another model, gusts, observation noise the filter reads,
    randomised cars, or a model symbol of the filter's that differs from the car's. The filter
    still runs; nothing then keeps the car in its set (docs/guarantees.md). And one where the
    design is given a disturbance bound and the car's disturbance exceeds it or drives another
    channel (`warn_beyond_the_bound`)."""
    warn_beyond_the_bound(owner, design, car)
    if not design.rate_invariant:
        return
    plant, p, own = car.plant, car.params, design.params
    reasons = [f"model={car.model!r}"] if car.model != "linear" else []
    reasons += [f"model={plant.model!r}"] if plant.model != "linear" else []
    reasons += ["gusts"] if plant.disturbance is not None else []
    reasons += ["observation noise"] if plant.obs_noise is not None and not true_state else []
    reasons += ["randomised cars"] if plant.randomize else []
    reasons += [
        f"the filter's {name}={getattr(own, name):g} (the car's {getattr(p, name):g})"
        for name in ("l", "l_f", "l_r", "w", "V", "xi")
        if getattr(own, name) != getattr(p, name)
    ]
    if reasons:
        warnings.warn(
            f"{owner}: rate_invariant=True is proven on the filter's own model (3), and this car "
            f"is not it ({'; '.join(reasons)}): nothing keeps it in the invariant set",
            UncoveredCarWarning,
            stacklevel=3,  # the line that built the filter
        )


def warn_beyond_the_bound(owner: str, design: FilterDesign, car: Any) -> None:
    """An `UncoveredCarWarning` where ``design`` is given a disturbance bound and the car's
    disturbance reaches beyond it or is on another channel: the bound-given filter's theorem
    covers disturbances within its bound on its channel only. A car without one is covered."""
    bound, disturbance = design.gust.bound, car.plant.disturbance
    if not bound or disturbance is None:
        return
    reasons = []
    if disturbance.channel != design.gust.channel:
        reasons.append(f"its disturbance is on {disturbance.channel!r}")
    if abs(disturbance.amplitude) > bound:
        reasons.append(f"its disturbance reaches {abs(disturbance.amplitude):g} in size")
    if reasons:
        warnings.warn(
            f"{owner}: disturbance_bound={bound:g} on {design.gust.channel!r} is proven for "
            f"disturbances within it on that channel, and this car's are not "
            f"({'; '.join(reasons)}): nothing proves that it stays in the lane",
            UncoveredCarWarning,
            stacklevel=4,  # the line that built the filter
        )


def check_preview_for(owner: str, design: FilterDesign, car: Any) -> None:
    """A ValueError where the design previews farther than the road the env's episodes drive
    (`lanekeep_env.envs.course.Course.travel`), or where on this road its margins leave it no
    state (`lanekeep_env.model.every_instant_checks.check_road_margins`)."""
    course = car.course
    check_preview_road(owner, design.preview, design.params.V, course.travel)
    if design.preview is not None and course.curved:
        check_road_margins(owner, design, course.kappa_max, course.slope_max)
