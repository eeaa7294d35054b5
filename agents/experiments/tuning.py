"""The sweep's trials on Ray Tune (imports Ray: the `sweep` extra): the Tuner, the reports a
trial makes to it, and the ASHA scheduler that remembers which trials it stopped.

Tune stops a trial by ending its thread inside its report, after which its process may be gone
at once: the stopped trial cannot be trusted to write its own record. It saved its model and
its record so far (``progress.json``) just before that report, so the sweep promotes that
record to its ``run.json`` for each trial that the scheduler stopped, and for no other (a
trial stopped by Ctrl-C stays unfinished, to be trained again).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from ray import tune
from ray.tune.schedulers import ASHAScheduler

from agents.experiments.search import METRIC, PROGRESS_FILE, TIME_ATTR
from agents.experiments.trials import training_row


def scheduler(settings: dict[str, Any] | None) -> RecordingASHA | None:
    """ASHA with ``settings`` (`agents.experiments.search.scheduler_settings`); None for none."""
    return None if settings is None else RecordingASHA(**settings)


class RecordingASHA(ASHAScheduler):
    """``ASHAScheduler`` that adds the name of each trial it stops to `stopped`."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.stopped: set[str] = set()

    def on_trial_result(self, tune_controller: Any, trial: Any, result: dict[str, Any]) -> str:
        decision = str(super().on_trial_result(tune_controller, trial, result))
        if decision == self.STOP:
            self.stopped.add(str(trial.config["config"]["name"]))
        return decision


def tune_trials(
    trainable: Callable[[dict[str, Any]], None],
    configs: list[dict[str, Any]],
    storage: Path,
    workers: int | None,
    names: Callable[[Any], str],
    scheduler: Any = None,
) -> None:
    """Run ``trainable`` once per config as a Ray Tune grid under ``scheduler`` (None: Tune's
    first-in first-out), ``workers`` trials at a time; a RuntimeError if any trial failed."""
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": 1}),
        param_space={"config": tune.grid_search(configs)},
        tune_config=tune.TuneConfig(
            max_concurrent_trials=workers,
            trial_dirname_creator=names,
            reuse_actors=True,  # a process runs many trials: imports once
            scheduler=scheduler,
        ),
        run_config=tune.RunConfig(name="tune", storage_path=str(storage.resolve()), verbose=1),
    )
    results = tuner.fit()
    if results.errors:
        raise RuntimeError(f"{len(results.errors)} trial(s) failed; the first: {results.errors[0]}")


def report_to_tune(run: dict[str, Any]) -> None:
    """Hand Tune a trial's record so far (``agents.rl.ppo.train``'s ``progress``): its steps
    and `METRIC`. Where the scheduler stops the trial, this call does not return: Tune ends
    the trial's thread in it (``SystemExit(0)``, which Tune takes as a clean end)."""
    row = training_row(run)
    tune.report(
        {
            TIME_ATTR: run["timesteps_trained"],
            METRIC: row[METRIC],
            "final_episode_cost": row["final_episode_cost"],
        }
    )


def keep_stopped(scheduler: Any, root: Path) -> None:
    """Promote the record that each trial the scheduler stopped saved at its last report
    (``progress.json``) to its ``run.json``: the trial is finished, at fewer steps."""
    for name in sorted(getattr(scheduler, "stopped", ())):
        out = root / "trials" / name
        if (out / PROGRESS_FILE).is_file() and not (out / "run.json").is_file():
            (out / PROGRESS_FILE).replace(out / "run.json")
