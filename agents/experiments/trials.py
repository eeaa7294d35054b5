"""A sweep's trials on disk: what a trial is, whether it is finished, and the table of them.

A trial's folder ``<root>/trials/<name>`` holds ``model.zip`` and ``run.json`` (written last,
whole, by ``agents.rl.ppo.train``) and ``evaluations.json`` (its cells, added as they finish).
A trial that a scheduler stopped early is finished too: its ``run.json`` records the steps it
trained (``timesteps_trained``, fewer than its ``timesteps``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path
from typing import Any

from agents.reporting.files import write_rows
from agents.rl.runs import run_name
from lanekeep_env.core.params import Params

TRAILING = 10  # episodes in a trial's final return and cost


@dataclasses.dataclass(frozen=True)
class Trial:
    """One training run of the grid; `name` is its folder."""

    task: str = "track"
    filter: str = "none"
    seed: int = 0
    xi: float = Params.xi
    intervention_penalty: float = 0.0
    cost_limit: float | None = None
    corrected_actions: bool = False
    timesteps: int = 100_000
    algorithm: str = "ppo"
    hyperparameters: dict[str, Any] = dataclasses.field(default_factory=dict, hash=False)
    """The algorithm's hyperparameters given over its defaults (a trial is hashed without
    them, and compared with them)."""
    lagrangian_lr: float | None = None
    """PPO-Lagrangian's dual-ascent rate; None: the default, ``LAGRANGIAN_LR``."""
    lagrangian: str = "ppo-lag"
    """PPO-Lagrangian's variant (`agents.rl.safe_rl.LAGRANGIANS`); it means nothing, and is
    the default, without a cost limit."""
    censored_actions: bool = False
    """Learn from the corrected action by its censored likelihood (`agents.rl.censored`)."""

    @property
    def name(self) -> str:
        return run_name(
            self.task,
            self.filter,
            self.seed,
            self.intervention_penalty,
            self.cost_limit,
            self.corrected_actions,
            self.xi,
            self.algorithm,
            self.hyperparameters,
            self.lagrangian_lr,
            self.lagrangian,
            self.censored_actions,
        )

    @property
    def variant(self) -> str:
        """The name less the seed: what the seeds of one setting share."""
        return self.name.rsplit("_s", 1)[0]

    def settings(self) -> dict[str, Any]:
        """What ``run.json`` records of this trial (a finished trial must match them all)."""
        from agents.rl.algorithms import effective_hyperparameters
        from agents.rl.ppo_lagrangian import DEFAULT_SETTINGS
        from agents.rl.safe_rl import LAGRANGIAN_LR

        own = dataclasses.asdict(self)
        del own["xi"], own["hyperparameters"]  # xi is in env_kwargs
        rate = None if self.cost_limit is None else self.lagrangian_lr or LAGRANGIAN_LR
        variant = None if self.cost_limit is None else self.lagrangian
        return {
            **own,
            "lagrangian_lr": rate,
            "lagrangian": variant,
            "ppo_lagrangian": DEFAULT_SETTINGS if variant == "ppo-lag" else None,
            "hyperparameters": effective_hyperparameters(self.algorithm, self.hyperparameters),
            "hyperparameter_overrides": self.hyperparameters,
        }


def trial_of(run: dict[str, Any]) -> Trial | None:
    """The trial that a run record is of (None: it is no sweep's), as `Trial.settings` and
    ``env_kwargs`` record it; records written before there were algorithms are PPO's, and
    those with a cost limit written before there were two Lagrangians the shaped one's."""
    from agents.rl.algorithms import recorded_lagrangian
    from agents.rl.safe_rl import LAGRANGIAN_LR

    try:
        rate = run.get("lagrangian_lr")
        fields = {k: run[k] for k in TRIAL_KEYS}
        return Trial(
            **fields,
            xi=run["env_kwargs"]["xi"],
            algorithm=run.get("algorithm", "ppo"),
            hyperparameters=run.get("hyperparameter_overrides", {}),
            lagrangian_lr=None if rate is None or math.isclose(rate, LAGRANGIAN_LR) else rate,
            lagrangian=recorded_lagrangian(run) or Trial.lagrangian,
            censored_actions=run.get("censored_actions", False),  # none before there was one
        )
    except (KeyError, TypeError):
        return None


TRIAL_KEYS = (
    "task",
    "filter",
    "seed",
    "intervention_penalty",
    "cost_limit",
    "corrected_actions",
    "timesteps",
)  # what every run.json of a sweep records as the trial has it
EVALUATED = (
    "episodes",
    "violation_rate",
    "mean_tracking_error",
    "filter_active_fraction",
    "singular_rate",
)


def folder(root: Path, trial: Trial) -> Path:
    """Where ``trial`` lives in the sweep at ``root``."""
    return root / "trials" / trial.name


def finished(trial: Trial, out: Path) -> bool:
    """Whether ``out`` holds a finished run of exactly this trial (its algorithm and its
    hyperparameters, today's defaults under those it gives, the dual-ascent rate), and its
    model. A run stopped early by a scheduler is finished."""
    if not (out / "run.json").is_file() or not (out / "model.zip").is_file():
        return False
    from agents.rl.algorithms import recorded_algorithm, recorded_lagrangian

    run = read_run(out)
    algorithm, hyperparameters = recorded_algorithm(run)
    recorded = {
        **run,
        "algorithm": algorithm,
        "hyperparameters": hyperparameters,
        "hyperparameter_overrides": run.get("hyperparameter_overrides", {}),
        "lagrangian": recorded_lagrangian(run),
        "ppo_lagrangian": run.get("ppo_lagrangian"),  # none before it was recorded: not ours
        "censored_actions": run.get("censored_actions", False),
    }  # a record of before there were algorithms (PPO's) or two Lagrangians (the shaped one)
    expected = {**trial.settings(), "n_envs": 1}
    return run.get("env_kwargs", {}).get("xi") == trial.xi and all(
        recorded.get(key) == value for key, value in json.loads(json.dumps(expected)).items()
    )


def read_run(out: Path) -> dict[str, Any]:
    return read_json(out / "run.json")


def read_json(path: Path) -> Any:
    """``path``'s JSON, or a ValueError naming the file."""
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not valid JSON ({error}); remove it to redo that work") from None


def training_row(run: dict[str, Any]) -> dict[str, Any]:
    """A trial's training figures: safety counts, the task return and episode cost of its last
    TRAILING episodes, the final and the largest Lagrange multiplier, the steps it trained
    (fewer than its budget where a scheduler stopped it) and the wall time."""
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
        "timesteps_trained": run.get("timesteps_trained", s["steps"]),
        "train_seconds": run["train_seconds"],
    }


def read_evaluations(out: Path) -> dict[str, dict[str, Any]]:
    """The cells kept in the trial folder ``out`` (none yet: empty)."""
    path = out / "evaluations.json"
    return read_json(path) if path.is_file() else {}


def table(root: Path) -> list[dict[str, Any]]:
    """One row per finished trial under ``root/trials``: its settings (each hyperparameter it
    gives as ``hp_<key>``), its training figures and its evaluations
    (``<deployment>_<figure>``), sorted by name. A folder that is not a
    sweep's trial (its name is not its run's, or its run is not a sweep's) is left out, with a
    warning."""
    rows = []
    for run_file in sorted((root / "trials").glob("*/run.json")):
        out, run = run_file.parent, read_run(run_file.parent)
        trial = trial_of(run)
        if trial is None or trial.name != out.name:
            warnings.warn(f"{out}: not a trial of this sweep; left out of the table", stacklevel=2)
            continue
        own = dataclasses.asdict(trial)
        own["lagrangian"] = trial.settings()["lagrangian"]  # none without a cost limit
        given = own.pop("hyperparameters")  # one column each: a search's table sorts by them
        row = {
            "name": trial.name,
            "variant": trial.variant,
            **own,
            **{f"hp_{key}": value for key, value in given.items()},
            **training_row(run),
        }
        for key, figures in read_evaluations(out).items():
            row |= {f"{key}_{name}": value for name, value in figures.items()}
        rows.append(row)
    return rows


def write_table(rows: list[dict[str, Any]], root: Path) -> None:
    """``results.json`` and ``results.csv`` (columns: the union over rows, blank where absent)."""
    write_rows(rows, root / "results.json", root / "results.csv")
    print(f"wrote {root / 'results.json'} and {root / 'results.csv'} ({len(rows)} trials)")
