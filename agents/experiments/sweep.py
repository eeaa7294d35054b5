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
import json
from pathlib import Path
from typing import Any

from agents.evaluation.cells import Cell
from agents.experiments import distributed, search
from agents.experiments.sweep_grid import OWN, grid, parse_args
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

__all__ = [
    "OWN",
    "Deployment",
    "Trial",
    "deployments",
    "evaluate_trials",
    "grid",
    "main",
    "parse_args",
    "read_evaluations",
    "read_run",
    "table",
    "train_trials",
]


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
            censored_actions=trial.censored_actions,
            algorithm=trial.algorithm,
            hyperparameters=trial.hyperparameters,
            progress=None if report_every is None else tuning.report_to_tune,
            progress_every=report_every or search.REPORT_EVERY,
            lagrangian_lr=trial.lagrangian_lr or LAGRANGIAN_LR,
            lagrangian=trial.lagrangian,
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
