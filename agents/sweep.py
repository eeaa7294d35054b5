"""A grid of PPO runs on Ray: Ray Tune trains the trials, Ray tasks evaluate what they learned.

    python -m agents.sweep --filters none lccbf --tasks track --seeds 0 1 2
    python -m agents.sweep --filters lccbf --penalties 0 0.1 1 10 --seeds 0 1 2
    python -m agents.sweep --filters none --cost-limits none 5 25 --seeds 0 1 2
    python -m agents.sweep --filters lccbf --corrected-actions on --address auto  # a cluster

The grid is every combination of ``--tasks``, ``--filters``, ``--lags`` (the car's and the
filter's lag, s), ``--penalties`` (``agents.train --intervention-penalty``), ``--cost-limits``
(PPO-Lagrangian's limit; ``none``: plain PPO), ``--corrected-actions`` and ``--seeds``, less the
combinations that mean nothing: a penalty or corrected actions without a filter. Each trial
trains ``agents.ppo.train`` into ``<out>/trials/<name>/`` (``model.zip`` and ``run.json``).
Then every trained policy is evaluated, one Ray task per cell, under each ``--deploy-filters``
on the car of each ``--deploy-lags`` (``own``: its training lag), on ``--episodes`` episodes
from S_lc ∩ S~; each trial keeps its cells in ``evaluations.json``.

Resume: a trial whose folder holds ``run.json`` for the same settings is not trained again,
and a cell already in ``evaluations.json`` is not run again; an interrupted sweep, run again,
does only what is left. The table gathers every finished trial under ``<out>/trials``, so that
sweeps run one after another into one folder make one table: ``<out>/results.json`` and
``<out>/results.csv``, one row per trial. Ray starts in this process (``--workers`` CPUs, no
dashboard) unless ``--address`` names a cluster.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import json
import math
from pathlib import Path
from typing import Any

from agents import distributed
from agents.cells import FILTER_NAMES
from agents.runs import run_name, write_text_atomic
from agents.tasks import TASKS
from lanekeep_env.params import Params
from wrappers import FILTERS

OWN = "own"
TRAILING = 10  # episodes in a trial's final return and cost


@dataclasses.dataclass(frozen=True)
class Trial:
    """One training run of the grid; :attr:`name` is its folder."""

    task: str = "track"
    filter: str = "none"
    seed: int = 0
    xi: float = Params.xi
    intervention_penalty: float = 0.0
    cost_limit: float | None = None
    corrected_actions: bool = False
    timesteps: int = 100_000

    @property
    def name(self) -> str:
        return run_name(self.task, self.filter, self.seed, self.intervention_penalty,
                        self.cost_limit, self.corrected_actions, self.xi)  # fmt: skip

    @property
    def variant(self) -> str:
        """The name less the seed: what the seeds of one setting share."""
        return self.name.rsplit("_s", 1)[0]

    def settings(self) -> dict[str, Any]:
        """What ``run.json`` records of this trial (a finished trial must match them all)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "xi"}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["track"], choices=TASKS)
    parser.add_argument("--filters", nargs="+", default=["none", "lccbf"],
                        choices=("none", *FILTERS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--lags", nargs="+", type=float, default=[Params.xi])
    parser.add_argument("--penalties", nargs="+", type=float, default=[0.0])
    parser.add_argument("--cost-limits", nargs="+", type=cost_limit, default=[None])
    parser.add_argument("--corrected-actions", nargs="+", default=["off"], choices=("off", "on"))
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes a cell")
    parser.add_argument("--deploy-filters", nargs="+", default=["none", "lccbf"],
                        choices=FILTER_NAMES)
    parser.add_argument("--deploy-lags", nargs="+", type=deploy_lag, default=[OWN])
    parser.add_argument("--out", type=Path, default=Path("results/sweep"))
    parser.add_argument("--workers", type=int, default=2,
                        help="trials at a time, and a local Ray's CPUs")
    parser.add_argument("--address", default=None, help="a Ray cluster to join (e.g. auto)")
    args = parser.parse_args(argv)
    if args.timesteps < 1 or args.episodes < 1 or args.workers < 1:
        parser.error("--timesteps, --episodes and --workers must be positive")
    for flag in ("penalties", "lags"):
        if not all(0 <= v < math.inf for v in getattr(args, flag)):
            parser.error(f"--{flag} {getattr(args, flag)}: each must be a finite number >= 0")
    if min(args.seeds) < 0:
        parser.error(f"--seeds {args.seeds}: seeds are integers >= 0")
    try:
        grid(args)
    except ValueError as error:
        parser.error(str(error))
    return args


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
    nothing but the name), in a fixed order. A ValueError if none is left, or if two would
    share a folder."""
    axes = (args.tasks, args.filters, args.lags, args.penalties, args.cost_limits,
            args.corrected_actions, args.seeds)  # fmt: skip
    trials = [
        Trial(task, filt, seed, xi, penalty, limit, corrected == "on", args.timesteps)
        for task, filt, xi, penalty, limit, corrected, seed in itertools.product(*axes)
        if filt != "none" or (penalty == 0 and corrected == "off")
    ]
    trials = list(dict.fromkeys(trials))
    if not trials:
        raise ValueError("the grid is empty: a penalty or corrected actions need a filter")
    names = [t.name for t in trials]
    if len(set(names)) < len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"two trials would share the folder {twice[0]}: settings that differ "
                         "beyond six significant digits")  # fmt: skip
    return trials


def run_trial(config: dict[str, Any]) -> None:
    """The Tune trainable: train the trial unless it is finished, report its training row."""
    from ray import tune

    tune.report(train_trial(Trial(**config["config"]["trial"]), Path(config["config"]["root"])))


def train_trial(trial: Trial, root: Path) -> dict[str, Any]:
    """Train ``trial`` into ``root/trials/<name>`` unless it is finished there; its row."""
    from agents.ppo import train

    out = root / "trials" / trial.name
    if not finished(trial, out):
        (out / "evaluations.json").unlink(missing_ok=True)  # the cells of another model
        train(out, filter=trial.filter, task=trial.task, timesteps=trial.timesteps,
              seed=trial.seed, intervention_penalty=trial.intervention_penalty,
              cost_limit=trial.cost_limit, corrected_actions=trial.corrected_actions,
              xi=trial.xi)  # fmt: skip
    return {"name": trial.name, **training_row(read_run(out))}


def finished(trial: Trial, out: Path) -> bool:
    """Whether ``out`` holds a finished run of exactly this trial, with today's PPO settings
    and dual-ascent rate."""
    if not (out / "run.json").is_file():
        return False
    from agents.ppo import PPO_SETTINGS
    from agents.safe_rl import LAGRANGIAN_LR

    run = read_run(out)
    expected = {**trial.settings(), "ppo": PPO_SETTINGS, "n_envs": 1,
                "lagrangian_lr": None if trial.cost_limit is None else LAGRANGIAN_LR}  # fmt: skip
    return run.get("env_kwargs", {}).get("xi") == trial.xi and all(
        run.get(key) == value for key, value in json.loads(json.dumps(expected)).items()
    )


def read_run(out: Path) -> dict[str, Any]:
    return json.loads((out / "run.json").read_text())


def training_row(run: dict[str, Any]) -> dict[str, Any]:
    """A trial's training figures: safety counts, the task return and episode cost of its last
    TRAILING episodes, the final and the largest Lagrange multiplier, and the wall time."""
    returns = [r for _, r in run["learning_curve"][-TRAILING:]]
    costs = [c for _, c in run["cost_curve"][-TRAILING:]]
    lambdas = [lam for _, lam in run.get("lagrange_multiplier_curve") or []]
    s = run["safety"]
    return {
        "train_violation_steps": s["violation_steps"],
        "train_violation_episodes": s["violation_episodes"],
        "train_episodes": s["episodes"],
        "train_filter_active_rate": s["filter_active_rate"],
        "final_return": sum(returns) / max(1, len(returns)),
        "final_episode_cost": sum(costs) / max(1, len(costs)),
        "lagrange_multiplier": lambdas[-1] if lambdas else None,
        "lagrange_multiplier_max": max(lambdas, default=None),
        "train_seconds": run["train_seconds"],
    }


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


def train_trials(trials: list[Trial], root: Path, workers: int, address: str | None) -> None:
    """Train, as one Ray Tune grid, the trials that are not finished under ``root/trials``."""
    pending = [t for t in trials if not finished(t, root / "trials" / t.name)]
    taken = [t.name for t in pending if (root / "trials" / t.name / "run.json").is_file()]
    if taken:
        raise ValueError(f"{root / 'trials' / taken[0]} holds a finished run with other settings "
                         f"({len(taken)} such): use another --out, or remove them to retrain")
    print(f"{len(trials)} trials: {len(trials) - len(pending)} finished, {len(pending)} to train")
    if pending:
        distributed.start(address, workers)
        configs = [{"name": t.name, "trial": dataclasses.asdict(t), "root": str(root.resolve())}
                   for t in pending]  # fmt: skip
        distributed.tune_grid(run_trial, configs, root, workers, trial_dirname)


def evaluate_trials(cells: list[Deployment], root: Path, episodes: int, workers: int,
                    address: str | None) -> None:  # fmt: skip
    """Evaluate the deployments that are not yet in their trial's ``evaluations.json``, on
    ``episodes`` episodes from S_lc ∩ S~, one Ray task a cell, and add them there."""
    from agents.evaluation import Cell

    todo = [d for d in cells if read_evaluations(root, d.trial).get(d.key, {})
            .get("episodes") != episodes]  # fmt: skip
    runs = [
        Cell(controller=str(root / "trials" / d.trial.name / "model.zip"), filter=d.filter,
             xi=d.xi, dt=read_run(root / "trials" / d.trial.name)["env_kwargs"]["dt"],
             task=d.trial.task, init_set="lccbf", episodes=episodes, seed=1)
        for d in todo
    ]  # fmt: skip

    def keep(index: int, row: dict[str, Any]) -> None:  # as each task returns
        d = todo[index]
        done = read_evaluations(root, d.trial) | {d.key: {k: row[k] for k in EVALUATED}}
        write_text_atomic(root / "trials" / d.trial.name / "evaluations.json",
                          json.dumps(done, indent=1))  # fmt: skip

    if runs:
        distributed.evaluate_cells(runs, "numpy", address, workers, on_row=keep)


EVALUATED = ("episodes", "violation_rate", "mean_tracking_error", "filter_active_fraction",
             "singular_rate")  # fmt: skip


def read_evaluations(root: Path, trial: Trial) -> dict[str, dict[str, Any]]:
    path = root / "trials" / trial.name / "evaluations.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def table(root: Path) -> list[dict[str, Any]]:
    """One row per finished trial under ``root/trials``: its settings, its training figures
    and its evaluations (``<deployment>_<figure>``), sorted by name."""
    rows = []
    for run_file in sorted((root / "trials").glob("*/run.json")):
        run = read_run(run_file.parent)
        trial = Trial(**{k: run[k] for k in Trial().settings()}, xi=run["env_kwargs"]["xi"])
        row = {"name": trial.name, "variant": trial.variant, **dataclasses.asdict(trial),
               **training_row(run)}  # fmt: skip
        for key, figures in read_evaluations(root, trial).items():
            row |= {f"{key}_{name}": value for name, value in figures.items()}
        rows.append(row)
    return rows


def write_table(rows: list[dict[str, Any]], root: Path) -> None:
    """``results.json`` and ``results.csv`` (columns: the union over rows, blank where absent)."""
    write_text_atomic(root / "results.json", json.dumps(rows, indent=1) + "\n")
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with (root / "results.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {root / 'results.json'} and {root / 'results.csv'} ({len(rows)} trials)")


def main(args: argparse.Namespace) -> list[dict[str, Any]]:
    distributed.require_ray()  # before anything runs
    trials = grid(args)
    train_trials(trials, args.out, args.workers, args.address)
    cells = [d for t in trials for d in deployments(t, args.deploy_filters, args.deploy_lags)]
    evaluate_trials(cells, args.out, args.episodes, args.workers, args.address)
    rows = table(args.out)
    write_table(rows, args.out)
    return rows


if __name__ == "__main__":
    try:
        main(parse_args())
    except ValueError as error:  # a folder that holds other trials: said before anything runs
        raise SystemExit(f"error: {error}") from None
