"""The sweep's command line and the grid of trials it makes (`agents.experiments.sweep` trains
and evaluates them): every flag checked, and the grid with its searched settings drawn, before
Ray starts."""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

from agents.evaluation.cells import FILTER_NAMES
from agents.experiments import distributed, search
from agents.experiments.trials import (
    Trial,
)
from agents.rl.cli import LAGRANGIAN_CHOICES, add_algorithm_arguments, checked_hyperparameters
from agents.rl.runs import check_out_place
from agents.rl.tasks import TASKS
from lanekeep_env.core.params import Params
from lanekeep_env.model.design import FILTER_CHOICES

OWN = "own"
"""``--deploy-lags own``: deploy each trial on the car of its own training lag."""


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=" ".join(__doc__.split("\n\n")[0].split()), allow_abbrev=False
    )
    parser.add_argument("--tasks", nargs="+", default=["track"], choices=TASKS)
    parser.add_argument("--filters", nargs="+", default=["none", "lccbf"], choices=FILTER_CHOICES)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--lags", nargs="+", type=float, default=[Params.xi])
    parser.add_argument("--penalties", nargs="+", type=float, default=[0.0])
    parser.add_argument("--cost-limits", nargs="+", type=cost_limit, default=[None])
    parser.add_argument(
        "--lagrangians",
        nargs="+",
        default=[LAGRANGIAN_CHOICES[0]],
        choices=LAGRANGIAN_CHOICES,
        help="PPO-Lagrangian's variants, for each cost limit (ppo-lag: OmniSafe's PPOLag)",
    )
    parser.add_argument("--corrected-actions", nargs="+", default=["off"], choices=("off", "on"))
    parser.add_argument("--censored-actions", nargs="+", default=["off"], choices=("off", "on"))
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes a cell")
    parser.add_argument(
        "--deploy-filters", nargs="+", default=["none", "lccbf"], choices=FILTER_NAMES
    )
    parser.add_argument("--deploy-lags", nargs="+", type=deploy_lag, default=[OWN])
    parser.add_argument("--out", type=Path, default=Path("results/sweep"))
    parser.add_argument(
        "--workers", type=int, default=2, help="trials at a time, and a local Ray's CPUs"
    )
    parser.add_argument("--address", default=None, help="a Ray cluster to join (e.g. auto)")
    add_algorithm_arguments(parser)
    search.add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        check_out_place(args.out)  # before Ray, which would die on it deep inside pyarrow
    except ValueError as error:
        parser.error(str(error))
    distributed.require_ray()  # names the extra, before any check needs what it installs
    if args.timesteps < 1 or args.episodes < 1 or args.workers < 1:
        parser.error("--timesteps, --episodes and --workers must be positive")
    for flag in ("penalties", "lags"):
        if not all(0 <= v < math.inf for v in getattr(args, flag)):
            parser.error(f"--{flag} {getattr(args, flag)}: each must be a finite number >= 0")
    if args.lagrangians != [Trial.lagrangian] and all(d is None for d in args.cost_limits):
        parser.error("--lagrangians needs a cost limit (--cost-limits)")
    if min(args.seeds) < 0:
        parser.error(f"--seeds {args.seeds}: seeds are integers >= 0")
    try:
        args.hyperparameters = checked_hyperparameters(args)
        search.check_args(args)
        space = search.search_space(args.search, args.algorithm)
        search.check_space(space, args.algorithm, args.hyperparameters)
        trials = grid(args)
        search.check_trials(trials)
        check_cars(trials, args)
    except ValueError as error:
        parser.error(str(error))
    return args


def check_cars(trials: list[Trial], args: argparse.Namespace) -> None:
    """A ValueError, before anything runs, for a lag that a trial's or a deployment's env and
    filter refuse (the env builds and resets each distinct one: a few milliseconds each)."""
    from agents.rl.ppo import make_task_env

    cars = {(t.task, t.filter, t.xi) for t in trials}
    cars |= {
        (t.task, f, float(lag))
        for t in trials
        for f in args.deploy_filters
        for lag in args.deploy_lags
        if lag != OWN
    }
    for task, filt, xi in sorted(cars):
        try:
            make_task_env(filt, task, xi=xi).reset(seed=0)
        except ValueError as error:
            raise ValueError(f"task {task}, filter {filt}, lag {xi:g} s: {error}") from None


def cost_limit(text: str) -> float | None:
    """A ``--cost-limits`` value: ``none`` (plain PPO) or a number of violating steps >= 0."""
    rule = "a cost limit is 'none' or a finite number >= 0"
    return None if text == "none" else number_or(text, rule)


def deploy_lag(text: str) -> float | str:
    """A ``--deploy-lags`` value: ``own`` (the trial's lag) or seconds >= 0."""
    rule = "a lag is 'own' or a finite number of seconds >= 0"
    return OWN if text == OWN else number_or(text, rule)


def number_or(text: str, rule: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"{text!r}: {rule}")
    return value


def grid(args: argparse.Namespace) -> list[Trial]:
    """The trials, less a penalty or corrected actions without a filter (they would change
    nothing but the name), each with each configuration the search draws, in a fixed order.
    A ValueError if none is left, or if two would share a folder."""
    limits = [(None, Trial.lagrangian)] if None in args.cost_limits else []
    limits += [(d, v) for d in args.cost_limits if d is not None for v in args.lagrangians]
    relabel = [
        (corrected == "on", censored == "on")
        for corrected in args.corrected_actions
        for censored in args.censored_actions
        if "off" in (corrected, censored)  # one way of learning from the correction at a time
    ]
    axes = (args.tasks, args.filters, args.lags, args.penalties, limits, relabel)
    algorithm = {"algorithm": args.algorithm, "hyperparameters": args.hyperparameters}
    trials = [
        Trial(task, filt, seed, xi, penalty, d, corrected, args.timesteps, **algorithm, **own)
        for task, filt, xi, penalty, (d, v), (corrected, censored), seed in itertools.product(
            *axes, args.seeds
        )
        for own in [{"lagrangian": v, "censored_actions": censored}]
        if filt != "none" or (penalty == 0 and not corrected and not censored)
    ]
    space = search.search_space(args.search, args.algorithm)
    trials = search.sampled_trials(trials, search.draw(space, args.samples, args.search_seed))
    trials = list(dict.fromkeys(trials))
    if not trials:
        raise ValueError(
            "the grid is empty: a penalty and corrected or censored actions need a filter, "
            "and corrected and censored actions exclude each other"
        )
    names = [t.name for t in trials]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(
            f"two trials would share the folder {twice[0]}: settings that differ "
            "beyond six significant digits"
        )
    return trials
