"""Tune's ASHA scheduler, remembering which trials it stopped (imports Ray: the `sweep` extra).

Tune stops a trial by ending its thread inside its report, after which its process may be gone
at once: the stopped trial cannot be trusted to write its own record. It saved its model and
its record so far (``progress.json``) just before that report, so the sweep promotes that
record to its ``run.json`` for each trial that this scheduler stopped, and for no other (a
trial stopped by Ctrl-C stays unfinished, to be trained again).
"""

from __future__ import annotations

from typing import Any

from ray.tune.schedulers import ASHAScheduler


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
