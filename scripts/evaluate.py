"""How often does a controller leave the lane under each filter? Violation rates over a grid.

Every combination of the listed controllers, filters, lags, speeds, control periods, models and
initial-state sets is one cell of ``--episodes`` episodes (10 s each, or until the car leaves
the lane). All cells share ``--seed``, so cells that draw from the same set start from the same
states. Prints a table and writes one row per cell to ``<out>.json`` and ``<out>.csv``.

    python scripts/evaluate.py --filters none cbf lccbf bscbf hocbf --episodes 10000
    python scripts/evaluate.py --controllers linear limit --xi 0.1 0.3 0.6 --dt 0.01 0.1
    python scripts/evaluate.py --road curve random --radius 100 50 --feedforward full curvature
    python scripts/evaluate.py --model dynamic --tyres dry wet --V 10 30 --margin 0 0.1
    python scripts/evaluate.py --steer-rate-max 0.5 --disturbance 0.2 --obs-noise 0.05,0.005,0.005
    python scripts/evaluate.py --randomize xi=0.2:0.4 V=8:12 --filters none lccbf

The plant axes (``--model dynamic``, ``--tyres``, ``--steer-rate-max``, ``--disturbance`` and
its ``--disturbance-profile``/``--disturbance-channel``, ``--obs-noise``, ``--randomize``) are
the env's options of ``lanekeep_env.plant``; ``--margin`` (m) and ``--true-state`` are the
filter's. Cells with plant options run on the numpy path. ``--ray`` runs each cell as a Ray
task (``agents.distributed``): on a Ray started here with ``--workers`` CPUs, or on the cluster
at ``--address``.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path
from typing import Any

from common import check_writable, print_table, progress

from agents import evaluation
from agents.controllers.scripted import CONTROLLERS
from agents.experiments import distributed
from agents.rl.runs import write_rows
from agents.rl.tasks import TASKS
from lanekeep_env import plant
from lanekeep_env.model import lane
from lanekeep_env.model.safety import FEEDFORWARDS
from lanekeep_env.plant.vehicle import CHANNELS, TYRES
from lanekeep_env.road.named import ROAD_NAMES

DEFAULT_DT = 0.01
TABLE = [  # (title, key, format)
    ("controller", "controller", "{}"), ("task", "task", "{}"), ("filter", "filter", "{}"),
    ("xi", "xi", "{:g}"), ("xi_f", "xi_filter", "{}"), ("V", "V", "{:g}"), ("dt", "dt", "{:g}"),
    ("model", "model", "{}"), ("tyres", "tyres", "{}"), ("max rate", "steer_rate_max", "{:g}"),
    ("dist", "disturbance", "{:g}"), ("noise", "obs_noise", "{}"), ("margin", "margin", "{:g}"),
    ("gamma", "gamma", "{:g}"), ("true state", "true_state", "{}"),
    ("randomize", "randomize", "{}"),
    ("road", "road", "{}"), ("R", "radius", "{:g}"),
    ("ff", "feedforward", "{}"), ("init", "init_set", "{}"), ("episodes", "episodes", "{}"),
    ("viol", "violations", "{}"), ("rate", "violation_rate", "{:.4f}"), ("95% CI", "ci", "{}"),
    ("singular", "singular_rate", "{:.3f}"), ("max|d|deg", "max_abs_delta_deg", "{:.2f}"),
    ("mean|d|", "mean_abs_delta_deg", "{:.3f}"),
    ("rate deg/s", "mean_abs_steering_rate_deg_s", "{:.3f}"),
    ("active", "filter_active_fraction", "{:.3f}"), ("min h", "min_h", "{:+.2e}"),
    ("final|y|", "mean_final_abs_y", "{:.3f}"), ("track err", "mean_tracking_error", "{:.3f}"),
]  # fmt: skip


def parse_args(argv: list[str] | None = None) -> tuple[argparse.Namespace, list[evaluation.Cell]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--controllers",
        nargs="+",
        default=["linear"],
        help=f"{', '.join(CONTROLLERS)} (limit:F, bangbang:T take an argument), or a model .zip",
    )
    parser.add_argument(
        "--filters",
        nargs="+",
        default=list(evaluation.FILTER_NAMES),
        choices=evaluation.FILTER_NAMES,
    )
    parser.add_argument("--xi", nargs="+", type=float, default=[0.3], help="the car's lag (s)")
    parser.add_argument(
        "--xi-filter",
        nargs="+",
        type=lag_or_same,
        default=[None],
        help="the lag the filter assumes (s), or 'same' as the car's",
    )
    parser.add_argument("--V", nargs="+", type=float, default=[10.0], help="speed (m/s)")
    parser.add_argument(
        "--dt", nargs="+", type=float, default=None,
        help=f"control period (s), default {DEFAULT_DT}; a model file runs at its own",
    )  # fmt: skip
    parser.add_argument("--model", nargs="+", default=["linear"], choices=plant.MODELS)
    parser.add_argument("--tyres", nargs="+", default=[None], choices=list(TYRES),
                        help="the dynamic model's tyres")  # fmt: skip
    parser.add_argument("--steer-rate-max", nargs="+", type=float, default=[None],
                        help="steering rate limit (rad/s)")  # fmt: skip
    parser.add_argument("--disturbance", nargs="+", type=float, default=[None],
                        help="disturbance amplitude (m/s or rad/s, see --disturbance-channel): "
                        "the bound of gusts by default, or with --disturbance-profile constant "
                        "the value itself, of either sign")  # fmt: skip
    parser.add_argument("--disturbance-profile", default="gusts", choices=("constant", "gusts"))
    parser.add_argument("--disturbance-channel", default=CHANNELS[0], choices=CHANNELS)
    parser.add_argument("--obs-noise", nargs="+", type=noise_level, default=[None],
                        help="observation noise: one standard deviation, or y,psi,e")
    parser.add_argument("--randomize", nargs="+", type=parameter_range, default=[],
                        help="per-episode ranges, name=low:high (xi, V, l, C_f, C_r)")
    parser.add_argument("--margin", nargs="+", type=float, default=[0.0],
                        help="lane the filter keeps free on each side (m)")  # fmt: skip
    parser.add_argument("--gamma", nargs="+", type=float, default=[None],
                        help="the filter's class-K gain (1/s), default Table I's 1")
    parser.add_argument("--true-state", action="store_true",
                        help="the filter reads the true state, not the noisy observation")
    parser.add_argument("--init-sets", nargs="+", default=["lccbf"], choices=lane.INIT_SETS)
    parser.add_argument("--road", nargs="+", default=["straight"], choices=ROAD_NAMES)
    parser.add_argument(
        "--radius", nargs="+", type=float, default=[None],
        help="the radius (m) of a named curve; for random roads, the bound 1/radius on their "
        "curvature",
    )  # fmt: skip
    parser.add_argument(
        "--feedforward", nargs="+", default=["full"], choices=FEEDFORWARDS,
        help="what a filter knows of a curved road (full: l kappa + xi l dkappa/dt)",
    )  # fmt: skip
    parser.add_argument(
        "--task",
        default="center",
        choices=TASKS,
        help="the task of the named controllers (a model file brings its own)",
    )
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--continuous",
        action="store_true",
        help="the paper's instantaneous filter (10)-(11) instead of the sampled one",
    )
    parser.add_argument("--path", default="auto", choices=("auto", "numpy", "fused"))
    parser.add_argument("--ray", action="store_true",
                        help="each cell a Ray task (the sweep extra), on a local Ray by default")
    parser.add_argument("--address", default=None, help="with --ray: a Ray cluster to join")
    parser.add_argument("--workers", type=int, default=2, help="with --ray: a local Ray's CPUs")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/evaluation"),
        help="output stem: writes <out>.json and <out>.csv",
    )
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
        cells = build_cells(args)
    except (ValueError, TypeError, OSError, ImportError) as error:
        parser.error(str(error))
    return args, cells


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
    import agents

    return agents.load(name)


def build_cells(args: argparse.Namespace) -> list[evaluation.Cell]:
    """The grid. A model file brings its own task and control period, those it was trained on."""
    xi_filters = args.xi_filter
    cells = []
    for controller in args.controllers:
        policy = args.policies[controller]
        task = policy.task if policy else args.task
        periods = model_periods(policy, args.dt) if policy else args.dt or [DEFAULT_DT]
        grid = itertools.product(
            args.filters, args.xi, xi_filters, args.V, periods, args.model, args.init_sets,
            road_settings(args), plant_settings(args), args.margin, args.gamma,
        )
        for (filt, xi, xi_f, V, dt, model, init_set, (rd, radius, ff), plant_kw, margin,
             gamma) in grid:  # fmt: skip
            if filt in ("none", "cbf"):
                xi_f = None  # a filter with no lag of its own to assume
            if filt == "none":
                margin, gamma = 0.0, None
            cell = evaluation.Cell(
                controller=controller, filter=filt, xi=xi, xi_filter=xi_f, V=V, dt=dt,
                model=model, init_set=init_set, episodes=args.episodes, seed=args.seed,
                sampled=not args.continuous, task=task, road=rd, radius=radius,
                feedforward="full" if filt == "none" else ff, margin=margin, gamma=gamma,
                true_state=args.true_state and filt != "none",
                **{**plant_kw, "tyres": plant_kw["tyres"] if model == "dynamic" else None},
            )  # fmt: skip
            if cell not in cells:
                evaluation.check_observation(cell, policy)  # a model's own, before any work
                cells.append(cell)
    if not cells:
        raise ValueError("the grid is empty")
    if (args.margin != [0.0] or args.true_state or args.gamma != [None]) and set(
            args.filters) == {"none"}:  # fmt: skip
        raise ValueError("--margin, --gamma and --true-state are a filter's: add one to --filters")
    if args.path == "fused":
        for cell in cells:
            if not evaluation.runs_fused(cell, args.policies[cell.controller]):
                raise ValueError(
                    f"--path fused cannot run {cell}: it needs numba (the fast extra), the "
                    "linear model, the center task and a controller with a pure command"
                )
    return cells


def plant_settings(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The plant axes of the grid, as Cell arguments."""
    if args.tyres != [None] and "dynamic" not in args.model:
        raise ValueError(f"--tyres {args.tyres}: only --model dynamic has tyres")
    axes = itertools.product(args.tyres, args.steer_rate_max, args.disturbance, args.obs_noise)
    return [
        {"tyres": tyres, "steer_rate_max": rate, "disturbance": amplitude,
         "disturbance_profile": args.disturbance_profile,
         "disturbance_channel": args.disturbance_channel, "obs_noise": noise,
         "randomize": tuple(args.randomize)}
        for tyres, rate, amplitude, noise in axes
    ]  # fmt: skip


def road_settings(args: argparse.Namespace) -> list[tuple[str, float | None, str]]:
    """``(road, radius, feedforward)`` of the grid: a straight road takes neither."""
    if args.radius != [None] and set(args.road) == {"straight"}:
        raise ValueError(f"--radius {args.radius}: a straight road has no radius (add --road)")
    if args.feedforward != ["full"] and set(args.road) == {"straight"}:
        raise ValueError(f"--feedforward {args.feedforward}: a straight road has none (add --road)")
    settings = []
    for rd, radius, ff in itertools.product(args.road, args.radius, args.feedforward):
        setting = (rd, None, "full") if rd == "straight" else (rd, radius, ff)
        if setting not in settings:
            settings.append(setting)
    return settings


def model_periods(policy: Any, asked: list[float] | None) -> list[float]:
    """A model runs at the control period it was trained at; asking for another is an error."""
    own = float(policy.run["env_kwargs"]["dt"])
    if asked is not None and asked != [own]:
        raise ValueError(f"--dt {asked}: a model file runs at its own control period, {own} s")
    return [own]


def main(args: argparse.Namespace, cells: list[evaluation.Cell]) -> list[dict[str, Any]]:
    if args.ray:
        rows = distributed.evaluate_cells(cells, args.path, args.address, args.workers)
    else:
        rows = []
        for cell in progress(cells, "evaluating cells"):
            stats = evaluation.evaluate(cell, args.policies[cell.controller], args.path)
            rows.append(evaluation.summarize(cell, stats))
    print_table(rows, [(title, _reader(key, fmt)) for title, key, fmt in TABLE])
    write(rows, args.out)
    return rows


def _reader(key: str, fmt: str) -> Any:
    def read(row: dict[str, Any]) -> str | None:
        if key == "controller" and row[key].endswith(".zip"):
            return Path(row[key]).parent.name  # the model's folder names it
        if key == "ci":
            return f"[{row['ci_low']:.4f}, {row['ci_high']:.4f}]"
        if key == "disturbance" and row[key] is not None:
            return f"{row[key]:g} {row['disturbance_profile']} {row['disturbance_channel']}"
        if key == "randomize" and row[key]:
            return " ".join(f"{name}={low:g}:{high:g}" for name, low, high in row[key])
        return None if row[key] is None or row[key] == () else fmt.format(row[key])

    return read


def write(rows: list[dict[str, Any]], out: Path) -> None:
    json_path, csv_path = outputs(out)
    write_rows(rows, json_path, csv_path, indent=2)  # the pair together, never one of each
    print(f"wrote {json_path} and {csv_path}")


if __name__ == "__main__":
    main(*parse_args())
