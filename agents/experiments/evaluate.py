"""``scripts/evaluate.py``'s command: its flags, the grid of cells they make, the run (here or
as Ray tasks), the printed table and ``<out>.json`` with ``<out>.csv``; the script's docstring
is the command's help.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.controllers.scripted import CONTROLLERS
from agents.evaluation import grids, table
from agents.evaluation.cells import CAR_PARAMETERS
from agents.experiments import distributed
from agents.reporting.files import check_writable, write_rows
from agents.reporting.tables import print_table, progress
from agents.rl.tasks import TASKS
from lanekeep_env import plant
from lanekeep_env.model import lane
from lanekeep_env.model.design import FILTER_MODELS
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.model.vehicle import CHANNELS, TYRES
from lanekeep_env.road.named import ROAD_NAMES

DESCRIPTION = (
    "How often does a controller leave the lane under each filter? Violation rates over a grid."
)


def add_controller_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of the controllers, the filters and the task."""
    group = parser.add_argument_group("controllers and filters")
    group.add_argument(
        "--controllers",
        nargs="+",
        default=["linear"],
        help=f"{', '.join(CONTROLLERS)} (limit:F, bangbang:T take an argument), a model .zip, "
        "or module:Class, a class with predict() importable from here or sys.path",
    )
    group.add_argument(
        "--filters",
        nargs="+",
        default=list(evaluation.FILTER_NAMES),
        choices=evaluation.FILTER_NAMES,
    )
    group.add_argument(
        "--task",
        default="center",
        choices=TASKS,
        help="the task of the named controllers (a model file brings its own)",
    )


def add_car_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of the car: its lag, the filter's, speed, period, model and parameters."""
    group = parser.add_argument_group("the car")
    group.add_argument("--xi", nargs="+", type=float, default=[0.3], help="the car's lag (s)")
    group.add_argument(
        "--xi-filter",
        nargs="+",
        type=grids.lag_or_same,
        default=[None],
        help="the lag the filter assumes (s), or 'same' as the car's",
    )
    group.add_argument("--V", nargs="+", type=float, default=[10.0], help="speed (m/s)")
    group.add_argument(
        "--dt",
        nargs="+",
        type=float,
        default=None,
        help=f"control period (s), default {grids.DEFAULT_DT}; a model file runs at its own",
    )
    group.add_argument("--model", nargs="+", default=["linear"], choices=plant.MODELS)
    group.add_argument(
        "--param",
        action="append",
        type=grids.car_parameter,
        default=[],
        metavar="NAME=V[,V...]",
        help=f"a car parameter of the env ({', '.join(CAR_PARAMETERS)}), one value or an axis; "
        "repeat for several",
    )


def add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of the plant options: tyres, a rate limit, disturbances, noise, randomised cars."""
    group = parser.add_argument_group("plant options")
    group.add_argument(
        "--tyres", nargs="+", default=[None], choices=list(TYRES), help="the dynamic model's tyres"
    )
    group.add_argument(
        "--steer-rate-max",
        nargs="+",
        type=float,
        default=[None],
        help="steering rate limit (rad/s)",
    )
    group.add_argument(
        "--disturbance",
        nargs="+",
        type=float,
        default=[None],
        help="disturbance amplitude (m/s or rad/s, see --disturbance-channel): "
        "the bound of gusts by default, or with --disturbance-profile constant "
        "the value itself, of either sign",
    )
    group.add_argument("--disturbance-profile", default="gusts", choices=("constant", "gusts"))
    group.add_argument("--disturbance-channel", default=CHANNELS[0], choices=CHANNELS)
    group.add_argument(
        "--obs-noise",
        nargs="+",
        type=grids.noise_level,
        default=[None],
        help="observation noise: one standard deviation, or y,psi,e",
    )
    group.add_argument(
        "--randomize",
        nargs="+",
        type=grids.parameter_range,
        default=[],
        help="per-episode ranges, name=low:high (xi, V, l, C_f, C_r)",
    )


def add_filter_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of the filter's margin, gain and state, its form, and the initial-state sets."""
    group = parser.add_argument_group("the filter")
    group.add_argument(
        "--margin",
        nargs="+",
        type=float,
        default=[0.0],
        help="lane the filter keeps free on each side (m)",
    )
    group.add_argument(
        "--gamma",
        nargs="+",
        type=float,
        default=[None],
        help="the filter's class-K gain (1/s), default Table I's 1",
    )
    group.add_argument(
        "--true-state",
        action="store_true",
        help="the filter reads the true state, not the noisy observation",
    )
    group.add_argument(
        "--continuous",
        action="store_true",
        help="the paper's instantaneous filter (10)-(11) instead of the sampled one",
    )
    group.add_argument(
        "--instants",
        type=int,
        default=None,
        help="the every-instant filter: check each hold at this many instants, keeping the "
        "filter's barrier and the lane's >= 0 at every instant (sampled; on model (3), or on "
        "the tyre model with --filter-model dynamic; on a curved road with --preview)",
    )
    group.add_argument(
        "--disturbance-bound",
        type=grids.bound_or_same,
        default=None,
        help="with --instants, the disturbance the filter withstands (m/s or rad/s, on "
        "--disturbance-channel), or 'same': each cell's --disturbance",
    )
    group.add_argument(
        "--filter-steer-rate-max",
        type=grids.bound_or_same,
        default=None,
        help="with --instants, the steering-rate limit the filter's commands respect (rad/s), "
        "or 'same': each cell's --steer-rate-max",
    )
    group.add_argument(
        "--issf-epsilon",
        type=float,
        default=None,
        help="with --instants, eps_0 of the tunable input-to-state-safe term for the cells' "
        "disturbance of a bound the filter is not given",
    )
    group.add_argument(
        "--issf-lambda", type=float, default=0.0, help="lam of eps(B) = eps_0 exp(lam B)"
    )
    group.add_argument(
        "--preview",
        type=float,
        default=None,
        help="with --instants on a curved road (which needs it), how far ahead the filter "
        "previews the curvature, s",
    )
    group.add_argument(
        "--rate-invariant",
        action="store_true",
        help="with --filter-steer-rate-max, also keep the state in the filter's proven "
        "invariant set (lanekeep_env.model.rate_invariant)",
    )
    group.add_argument(
        "--filter-model",
        nargs="+",
        default=["linear"],
        choices=FILTER_MODELS,
        help="the model the filter is designed on: linear (3), or dynamic (the tyre model; "
        "lccbf and bscbf, with --model dynamic)",
    )
    group.add_argument(
        "--filter-tyres",
        nargs="+",
        default=[None],
        choices=list(TYRES),
        help="the tyres of a dynamic filter's model (default the car's)",
    )
    group.add_argument("--init-sets", nargs="+", default=["lccbf"], choices=lane.INIT_SETS)


def add_road_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of the roads: named, from files, their radius and what the filter knows of them."""
    group = parser.add_argument_group("roads")
    group.add_argument(
        "--road",
        nargs="+",
        default=None,
        choices=ROAD_NAMES,
        help="named roads (default straight, unless --road-file gives roads)",
    )
    group.add_argument(
        "--road-file",
        nargs="+",
        type=grids.road_file,
        default=[],
        metavar="FILE",
        help="roads of breakpoints: JSON as lanekeep_env.road.to_json writes it, or text lines "
        "'s kappa' (m, 1/m)",
    )
    group.add_argument(
        "--radius",
        nargs="+",
        type=float,
        default=[None],
        help="the radius (m) of a named curve; for random roads, the bound 1/radius on their "
        "curvature",
    )
    group.add_argument(
        "--feedforward",
        nargs="+",
        default=["full"],
        choices=FEEDFORWARDS,
        help="what a filter knows of a curved road (full: l kappa + xi l dkappa/dt)",
    )


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags of how many episodes, which path, Ray, and where the results go."""
    group = parser.add_argument_group("the run")
    group.add_argument("--episodes", type=int, default=1000)
    group.add_argument("--seed", type=int, default=0)
    group.add_argument("--path", default="auto", choices=("auto", "numpy", "fused"))
    group.add_argument(
        "--ray",
        action="store_true",
        help="each cell a Ray task (the sweep extra), on a local Ray by default",
    )
    group.add_argument("--address", default=None, help="with --ray: a Ray cluster to join")
    group.add_argument("--workers", type=int, default=2, help="with --ray: a local Ray's CPUs")
    group.add_argument(
        "--out",
        type=Path,
        default=Path("results/evaluation"),
        help="output stem: writes <out>.json and <out>.csv",
    )


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[evaluation.Cell]]:
    parser = argparse.ArgumentParser(description=DESCRIPTION, allow_abbrev=False)
    add_controller_arguments(parser)
    add_car_arguments(parser)
    add_plant_arguments(parser)
    add_filter_arguments(parser)
    add_road_arguments(parser)
    add_run_arguments(parser)
    args = parser.parse_args(argv)
    if args.address is not None and not args.ray:
        parser.error("--address needs --ray")
    if args.ray and args.workers < 1:
        parser.error(f"--workers {args.workers}: must be >= 1")
    try:
        if args.ray:
            distributed.require_ray()
        check_output(args.out)
        args.policies = {name: load_policy(name) for name in args.controllers}
        cells = grids.build_cells(args)
    except (ValueError, TypeError, OSError, ImportError) as error:
        parser.error(str(error))
    return args, cells


def main(args: argparse.Namespace, cells: list[evaluation.Cell]) -> list[dict[str, Any]]:
    if args.ray:
        for cell in cells:  # said here: a Ray worker's warnings do not reach this terminal
            evaluation.warn_unseen_road(cell, args.policies[cell.controller])
        rows = distributed.evaluate_cells(cells, args.path, args.address, args.workers)
    else:
        rows = []
        for cell in progress(cells, "evaluating cells"):
            stats = evaluation.evaluate(cell, args.policies[cell.controller], args.path)
            rows.append(evaluation.summarize(cell, stats))
    print_table(rows, table.columns(rows))
    write(rows, args.out)
    return rows


def outputs(out: Path) -> tuple[Path, Path]:
    """``<out>.json`` and ``<out>.csv``, appended to the stem (``v1.2`` is no suffix to swap)."""
    return out.with_name(out.name + ".json"), out.with_name(out.name + ".csv")


def check_output(out: Path) -> None:
    """Fail before any work if ``<out>.json`` and ``<out>.csv`` cannot be written."""
    if not out.name or out.name in (".", "..") or out.is_dir():
        raise ValueError(f"--out {str(out)!r}: needs a file name stem, e.g. results/evaluation")
    for path in outputs(out):
        if path.is_dir():
            raise ValueError(f"--out {str(out)!r}: {str(path)!r} is a folder")
    check_writable(out)


def load_policy(name: str) -> Any:
    """None for a named controller, else the model in the file ``name``."""
    if not name.endswith(".zip"):
        return None  # a named controller; the cells check its name
    from agents.rl.ppo import load  # the rl extra: imported only for a model file

    return load(name)


def write(rows: list[dict[str, Any]], out: Path) -> None:
    json_path, csv_path = outputs(out)
    write_rows(rows, json_path, csv_path, indent=2)  # the pair together, never one of each
    print(f"wrote {json_path} and {csv_path}")
