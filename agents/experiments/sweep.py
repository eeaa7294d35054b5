"""A grid (or a search) of training runs on Ray: Ray Tune trains the trials, Ray tasks evaluate
what they learned.

    python -m agents.sweep --filters none lccbf --tasks track --seeds 0 1 2
    python -m agents.sweep --filters lccbf --penalties 0 0.1 1 10 --seeds 0 1 2
    python -m agents.sweep --filters none --cost-limits none 5 25 --seeds 0 1 2
    python -m agents.sweep --filters lccbf --corrected-actions on --address auto  # a cluster
    python -m agents.sweep --filters lccbf --algorithm sac --set learning_starts=500
    python -m agents.sweep --filters lccbf --search learning_rate=loguniform:1e-5:1e-3 \
        --samples 8 --scheduler asha

The grid is every combination of ``--tasks``, ``--filters``, ``--lags`` (the car's and the
filter's lag, s), ``--penalties`` (``agents.train --intervention-penalty``), ``--cost-limits``
(PPO-Lagrangian's limit; ``none``: plain PPO), ``--corrected-actions`` and ``--seeds``, less the
combinations that mean nothing: a penalty or corrected actions without a filter. Every trial
trains ``--algorithm`` (PPO, SAC or TD3) with the hyperparameters of ``--hyperparameters`` and
``--set`` (as ``agents.train`` takes them). ``--search`` draws ``--samples`` configurations of
hyperparameters and settings from Ray Tune search spaces, each crossed with the grid, and
``--scheduler asha`` stops the trials that lag behind (``agents.experiments.search``). Each
trial trains ``agents.rl.ppo.train`` into ``<out>/trials/<name>/`` (``model.zip`` and
``run.json``).
Then every trained policy is evaluated, one Ray task per cell, under each ``--deploy-filters``
on the car of each ``--deploy-lags`` (``own``: its training lag), on ``--episodes`` episodes
from S_lc ∩ S~; each trial keeps its cells in ``evaluations.json``.

Resume: a trial whose folder holds ``run.json`` for the same settings (the algorithm and its
hyperparameters among them; a search draws the same trials again) is not trained again,
and a cell already in ``evaluations.json`` is not run again; an interrupted sweep, run again,
does only what is left. The table gathers every finished trial under ``<out>/trials``, so that
sweeps run one after another into one folder make one table: ``<out>/results.json`` and
``<out>/results.csv``, one row per trial. Ray starts in this process (``--workers`` CPUs, no
dashboard) unless ``--address`` names a cluster.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Any

from agents.evaluation.cells import FILTER_NAMES, Cell
from agents.experiments import distributed, search
from agents.experiments.trials import (
    EVALUATED,
    Trial,
    finished,
    folder,
    read_evaluations,
    read_run,
    table,
    training_row,
    write_table,
)
from agents.reporting.files import write_text_atomic
from agents.rl.cli import add_algorithm_arguments, checked_hyperparameters
from agents.rl.runs import check_out_place
from agents.rl.tasks import TASKS
from lanekeep_env.core.params import Params
from lanekeep_env.model.design import FILTER_CHOICES

OWN = "own"
__all__ = [
    "Deployment",
    "Trial",
    "deployments",
    "evaluate_trials",
    "grid",
    "main",
    "read_evaluations",
    "read_run",
    "table",
    "train_trials",
]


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
    parser.add_argument("--corrected-actions", nargs="+", default=["off"], choices=("off", "on"))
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
    axes = (
        args.tasks,
        args.filters,
        args.lags,
        args.penalties,
        args.cost_limits,
        args.corrected_actions,
        args.seeds,
    )
    algorithm = {"algorithm": args.algorithm, "hyperparameters": args.hyperparameters}
    trials = [
        Trial(task, filt, seed, xi, penalty, limit, corrected == "on", args.timesteps, **algorithm)
        for task, filt, xi, penalty, limit, corrected, seed in itertools.product(*axes)
        if filt != "none" or (penalty == 0 and corrected == "off")
    ]
    space = search.search_space(args.search, args.algorithm)
    trials = search.sampled_trials(trials, search.draw(space, args.samples, args.search_seed))
    trials = list(dict.fromkeys(trials))
    if not trials:
        raise ValueError("the grid is empty: a penalty or corrected actions need a filter")
    names = [t.name for t in trials]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(
            f"two trials would share the folder {twice[0]}: settings that differ "
            "beyond six significant digits"
        )
    return trials


def run_trial(config: dict[str, Any]) -> None:
    """The Tune trainable: train the trial unless it is finished, report its training row.
    Under a scheduler it reports as it trains; one that Tune stopped ends without a last
    report, as Tune expects of a stopped trial (it waits for none)."""
    from ray import tune

    given = config["config"]
    row = train_trial(Trial(**given["trial"]), Path(given["root"]), given["report"])
    tune.report({**row, search.TIME_ATTR: row["timesteps_trained"]})


def train_trial(trial: Trial, root: Path, report_every: int | None = None) -> dict[str, Any]:
    """Train ``trial`` into ``root/trials/<name>`` unless it is finished there; its row. With
    ``report_every`` steps, it reports to Tune that often (`search.report_to_tune`)."""
    from agents.experiments import tuning
    from agents.rl.ppo import train
    from agents.rl.safe_rl import LAGRANGIAN_LR

    out = folder(root, trial)
    if not finished(trial, out):
        (out / "evaluations.json").unlink(missing_ok=True)  # the cells of another model
        train(
            out,
            filter=trial.filter,
            task=trial.task,
            timesteps=trial.timesteps,
            seed=trial.seed,
            intervention_penalty=trial.intervention_penalty,
            cost_limit=trial.cost_limit,
            corrected_actions=trial.corrected_actions,
            algorithm=trial.algorithm,
            hyperparameters=trial.hyperparameters,
            progress=None if report_every is None else tuning.report_to_tune,
            progress_every=report_every or search.REPORT_EVERY,
            lagrangian_lr=trial.lagrangian_lr or LAGRANGIAN_LR,
            xi=trial.xi,
        )
    return {"name": trial.name, **training_row(read_run(out))}


def trial_dirname(tune_trial: Any) -> str:
    """Tune's folder for a trial: the trial's own name."""
    return str(tune_trial.config["config"]["name"])


def deployments(trial: Trial, filters: list[str], lags: list[float | str]) -> list[Deployment]:
    """``trial`` under each filter on the car of each lag (``own``: the trial's)."""
    cars = dict.fromkeys(trial.xi if lag == OWN else float(lag) for lag in lags)
    return [Deployment(trial, f, xi) for f in filters for xi in cars]


@dataclasses.dataclass(frozen=True)
class Deployment:
    """A trained trial evaluated under ``filter`` on a car of lag ``xi``."""

    trial: Trial
    filter: str
    xi: float

    @property
    def key(self) -> str:
        """Its column prefix: the filter, and the car's lag where it is not the trial's."""
        return self.filter if self.xi == self.trial.xi else f"{self.filter}_xi{self.xi:g}"

    def cell(self, root: Path, episodes: int) -> Cell:
        """Its evaluation: the trial's model in the sweep at ``root`` on ``episodes`` episodes
        from S_lc ∩ S~ (seed 1: the same starts for every trial), at the trial's period."""
        out = folder(root, self.trial)
        return Cell(
            controller=str(out / "model.zip"),
            filter=self.filter,
            xi=self.xi,
            dt=read_run(out)["env_kwargs"]["dt"],
            task=self.trial.task,
            init_set="lccbf",
            episodes=episodes,
            seed=1,
        )


def train_trials(
    trials: list[Trial],
    root: Path,
    workers: int,
    address: str | None,
    scheduler: dict[str, Any] | None = None,
    report_every: int | None = None,
) -> None:
    """Train, as one Ray Tune grid, the trials that are not finished under ``root/trials``:
    under ASHA with the ``scheduler`` settings, if given, to which each trial reports every
    ``report_every`` steps (`agents.experiments.search.scheduler_settings`)."""
    pending = [t for t in trials if not finished(t, folder(root, t))]
    taken = [
        folder(root, t)
        for t in pending  # a finished run of other settings: not ours
        if all((folder(root, t) / f).is_file() for f in ("run.json", "model.zip"))
    ]
    if taken:
        raise ValueError(
            f"{taken[0]} holds a finished run with other settings ({len(taken)} "
            "such): use another --out, or remove them to retrain"
        )
    print(f"{len(trials)} trials: {len(trials) - len(pending)} finished, {len(pending)} to train")
    if pending:
        distributed.start(address, workers)
        configs = [
            {
                "name": t.name,
                "trial": dataclasses.asdict(t),
                "root": str(root.resolve()),
                "report": report_every,
            }
            for t in pending
        ]
        from agents.experiments import tuning  # Ray's, checked at parse time

        asha = tuning.scheduler(scheduler)
        tuning.tune_trials(run_trial, configs, root, workers, trial_dirname, asha)
        tuning.keep_stopped(asha, root)
        left = [t for t in pending if not finished(t, folder(root, t))]
        if left:  # Tune stops on Ctrl-C and returns as if done
            raise SystemExit(
                f"interrupted: {len(left)} of {len(pending)} trials unfinished; "
                "run the same command again to resume"
            )


def evaluate_trials(
    cells: list[Deployment], root: Path, episodes: int, workers: int, address: str | None
) -> None:
    """Evaluate the deployments that are not yet in their trial's ``evaluations.json``, on
    ``episodes`` episodes from S_lc ∩ S~, one Ray task a cell, and add them there."""
    todo = [
        d
        for d in cells
        if read_evaluations(folder(root, d.trial)).get(d.key, {}).get("episodes") != episodes
    ]
    runs = [d.cell(root, episodes) for d in todo]

    def keep(index: int, row: dict[str, Any]) -> None:  # as each task returns
        d = todo[index]
        done = read_evaluations(folder(root, d.trial)) | {d.key: {k: row[k] for k in EVALUATED}}
        write_text_atomic(folder(root, d.trial) / "evaluations.json", json.dumps(done, indent=1))

    if runs:
        distributed.evaluate_cells(runs, "numpy", address, workers, on_row=keep)


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    trials = grid(args)
    scheduler, every = search.scheduler_settings(args), search.report_interval(args)
    train_trials(trials, args.out, args.workers, args.address, scheduler, every)
    cells = [d for t in trials for d in deployments(t, args.deploy_filters, args.deploy_lags)]
    evaluate_trials(cells, args.out, args.episodes, args.workers, args.address)
    rows = table(args.out)
    write_table(rows, args.out)
    return rows


if __name__ == "__main__":
    try:
        main(parse_args())
    except (ValueError, ConnectionError) as error:  # other trials in --out; no cluster there
        raise SystemExit(f"error: {error}") from None
