"""The grid of ``scripts/evaluate.py``: its flags' parsers, the cells of every combination of
its axes (a model file brings its own task, control period and observation), the printed
table's columns and the rows written to ``<out>.json`` and ``<out>.csv``."""

from __future__ import annotations

import argparse
import difflib
import itertools
from collections.abc import Iterator
from typing import Any

from agents import evaluation
from agents.evaluation import roads
from agents.evaluation.cells import CAR_PARAMETERS
from agents.evaluation.engine import FUSED_NEEDS
from agents.evaluation.roads import RoadSpec
from lanekeep_env.road.centerline import Road
from lanekeep_env.road.named import RandomRoads

DEFAULT_DT = 0.01


def noise_level(text: str) -> float | tuple[float, float, float]:
    """An ``--obs-noise`` value: ``0.05`` for all three components, or ``0.05,0.005,0.005``."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: a number, or three as y,psi,e") from None
    if len(values) == 1:
        return values[0]
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: a number, or three as y,psi,e")
    return values[0], values[1], values[2]


def parameter_range(text: str) -> tuple[str, float, float]:
    """A ``--randomize`` value, ``name=low:high``."""
    name, _, bounds = text.partition("=")
    low, colon, high = bounds.partition(":")
    try:
        if not colon:
            raise ValueError
        return name, float(low), float(high)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be name=low:high") from None


def lag_or_same(text: str) -> float | None:
    """A ``--xi-filter`` value: a lag in s, or ``same`` (None: the car's own lag)."""
    if text == "same":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a lag in s nor 'same'") from None


def bound_or_same(text: str) -> float | str:
    """A ``--disturbance-bound`` value: a bound (m/s or rad/s), or ``same`` (the cell's own)."""
    if text == "same":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a bound nor 'same'") from None


def filter_bound(args: argparse.Namespace, plant_kw: dict[str, Any], flag: str) -> float | None:
    """What the filter is given of a plant option in a cell: ``--disturbance-bound`` or
    ``--filter-steer-rate-max`` (``flag``: ``disturbance`` or ``steer_rate_max``), or the
    cell's own value where it says ``same`` (None where the cell has none)."""
    name = "disturbance_bound" if flag == "disturbance" else f"filter_{flag}"
    given = getattr(args, name)
    if given == "same" and plant_kw[flag] is None:
        option = "--" + flag.replace("_", "-")
        raise ValueError(f"--{name.replace('_', '-')} same: a cell has no {option} to take")
    return plant_kw[flag] if given == "same" else given


def every_instant_kwargs(
    args: argparse.Namespace, plant_kw: dict[str, Any], rd: RoadSpec
) -> dict[str, Any]:
    """A filter's every-instant options in a cell on road ``rd``: its instants, what it is
    given of the cell's disturbance and rate limit, and its preview (on a curved road)."""
    return {
        "preview": args.preview if roads.is_curved(rd) else None,
        "instants": args.instants,
        "disturbance_bound": filter_bound(args, plant_kw, "disturbance"),
        "filter_steer_rate_max": filter_bound(args, plant_kw, "steer_rate_max"),
        "issf_epsilon": args.issf_epsilon,
        "issf_lambda": args.issf_lambda,
        "rate_invariant": args.rate_invariant,
    }


def build_cells(args: argparse.Namespace) -> list[evaluation.Cell]:
    """The grid. A model file brings its own task and control period, those it was trained on."""
    cells: list[evaluation.Cell] = []
    for controller in args.controllers:
        policy = args.policies[controller]
        for cell in controller_cells(args, controller, policy):
            if cell not in cells:
                evaluation.check_observation(cell, policy)  # a model's own, before any work
                cells.append(cell)
    if not cells:
        raise ValueError("the grid is empty")
    own = args.margin != [0.0] or args.true_state or args.gamma != [None]
    own = own or args.instants is not None or args.disturbance_bound is not None
    own = own or args.filter_steer_rate_max is not None or args.issf_epsilon is not None
    own = own or args.preview is not None or args.rate_invariant
    if own and set(args.filters) == {"none"}:
        raise ValueError(
            "--margin, --gamma, --instants, --disturbance-bound, --filter-steer-rate-max, "
            "--issf-epsilon, --preview, --rate-invariant and --true-state are a filter's: add "
            "one to --filters"
        )
    if args.path == "fused":
        for cell in cells:
            if not evaluation.runs_fused(cell, args.policies[cell.controller]):
                raise ValueError(f"--path fused cannot run {cell}: it needs {FUSED_NEEDS}")
    return cells


def controller_cells(
    args: argparse.Namespace, controller: str, policy: Any
) -> Iterator[evaluation.Cell]:
    """The cells of one controller: every combination of the other axes."""
    task = policy.task if policy else args.task
    periods = model_periods(policy, args.dt) if policy else args.dt or [DEFAULT_DT]
    grid: Iterator[tuple[Any, ...]] = itertools.product(  # 14 axes: past typeshed's overloads
        args.filters,
        args.xi,
        args.xi_filter,
        args.V,
        periods,
        args.model,
        args.init_sets,
        road_settings(args),
        plant_settings(args),
        args.margin,
        args.gamma,
        car_settings(args),
        args.filter_model,
        args.filter_tyres,
    )
    for filt, xi, xi_f, V, dt, model, init_set, road, plant_kw, margin, gamma, car, *fm in grid:
        rd, radius, ff = road
        if filt in ("none", "cbf"):
            xi_f = None  # a filter with no lag of its own to assume
        if filt == "none":
            margin, gamma, fm = 0.0, None, ["linear", None]
        yield evaluation.Cell(
            controller=controller,
            filter=filt,
            xi=xi,
            xi_filter=xi_f,
            V=V,
            dt=dt,
            model=model,
            init_set=init_set,
            episodes=args.episodes,
            seed=args.seed,
            sampled=not args.continuous,
            task=task,
            road=rd,
            radius=radius,
            feedforward="full" if filt == "none" else ff,
            margin=margin,
            gamma=gamma,
            true_state=args.true_state and filt != "none",
            **({} if filt == "none" else every_instant_kwargs(args, plant_kw, rd)),
            filter_model=fm[0],
            filter_tyres=fm[1],
            **{**plant_kw, "tyres": plant_kw["tyres"] if model == "dynamic" else None},
            **car,
        )


def plant_settings(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The plant axes of the grid, as Cell arguments."""
    if args.tyres != [None] and "dynamic" not in args.model:
        raise ValueError(f"--tyres {args.tyres}: only --model dynamic has tyres")
    axes = itertools.product(args.tyres, args.steer_rate_max, args.disturbance, args.obs_noise)
    return [
        {
            "tyres": tyres,
            "steer_rate_max": rate,
            "disturbance": amplitude,
            "disturbance_profile": args.disturbance_profile,
            "disturbance_channel": args.disturbance_channel,
            "obs_noise": noise,
            "randomize": tuple(args.randomize),
        }
        for tyres, rate, amplitude, noise in axes
    ]


def road_settings(args: argparse.Namespace) -> list[tuple[RoadSpec, float | None, str]]:
    """``(road, radius, feedforward)`` of the grid: the named roads (``straight`` unless
    ``--road-file`` gives roads) and the roads of the files; only a named curve takes a radius,
    and a straight road no feedforward."""
    named = args.road or ([] if args.road_file else ["straight"])
    every = [*named, *args.road_file]
    if args.radius != [None] and set(named) <= {"straight"}:
        raise ValueError(
            f"--radius {args.radius}: only a named curve has a radius (add --road); "
            "a road file gives its own curvature"
        )
    curved = any(roads.is_curved(rd) for rd in every)
    if args.feedforward != ["full"] and not curved:
        raise ValueError(f"--feedforward {args.feedforward}: a straight road has none (add --road)")
    if args.preview is not None and not curved:
        raise ValueError(f"--preview {args.preview}: a straight road has none (add --road)")
    settings: list[tuple[RoadSpec, float | None, str]] = []
    for rd, radius, ff in itertools.product(every, args.radius, args.feedforward):
        if not roads.is_curved(rd):
            setting: tuple[RoadSpec, float | None, str] = (rd, None, "full")
        else:
            setting = (rd, radius if isinstance(rd, str) else None, ff)
        if setting not in settings:
            settings.append(setting)
    return settings


def car_parameter(text: str) -> tuple[str, list[float]]:
    """A ``--param`` value, ``name=value`` or ``name=v1,v2,...`` (an axis of the grid), for a
    car parameter the env takes (`agents.evaluation.cells.CAR_PARAMETERS`)."""
    name, equals, values = text.partition("=")
    name = name.strip()
    if name in ("xi", "V"):
        raise argparse.ArgumentTypeError(f"{text!r}: the car's {name} has --{name} of its own")
    if name not in CAR_PARAMETERS:
        close = difflib.get_close_matches(name, CAR_PARAMETERS, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise argparse.ArgumentTypeError(
            f"{text!r}: {name!r} is no car parameter of the env; {hint}"
            f"it takes {', '.join(CAR_PARAMETERS)} (and --xi, --V)"
        )
    try:
        if not equals:
            raise ValueError
        return name, [float(v) for v in values.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be name=value or name=v1,v2") from None


def car_settings(args: argparse.Namespace) -> list[dict[str, float]]:
    """The car parameters' axes of the grid, as Cell arguments (none: the env's defaults)."""
    names = [name for name, _ in args.param]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f"--param {twice[0]}: given twice; give its values as {twice[0]}=a,b")
    axes = itertools.product(*(values for _, values in args.param))
    return [dict(zip(names, combination, strict=True)) for combination in axes]


def road_file(text: str) -> Road | RandomRoads:
    """A ``--road-file`` value: the road in that file (`agents.evaluation.roads`)."""
    try:
        return roads.read_road_file(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--road-file ")) from None


def model_periods(policy: Any, asked: list[float] | None) -> list[float]:
    """A model runs at the control period it was trained at; asking for another is an error."""
    own = float(policy.run["env_kwargs"]["dt"])
    if asked is not None and asked != [own]:
        raise ValueError(f"--dt {asked}: a model file runs at its own control period, {own} s")
    return [own]
