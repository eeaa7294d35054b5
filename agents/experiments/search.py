"""The sweep's search: Ray Tune search spaces over its settings, and the ASHA scheduler.

``--search KEY=SPEC`` (repeatable) searches a key: any hyperparameter of the algorithm (``lr``
is ``learning_rate``), or one of the trial's `SETTINGS` (the intervention penalty, the
PPO-Lagrangian cost limit and its dual-ascent rate). A SPEC is one of

    uniform:A:B     a float drawn uniformly from [A, B]        (tune.uniform)
    loguniform:A:B  a float drawn log-uniformly, 0 < A < B     (tune.loguniform)
    randint:A:B     an integer A <= n < B                      (tune.randint)
    choice:X,Y,Z    one of the values, each equally likely     (tune.choice)
    grid:X,Y,Z      every value, in each sample                (tune.grid_search)

(values as JSON literals, else strings). ``--samples N`` draws N configurations, as Tune's
``num_samples``: each is the grid of the ``grid:`` keys with the other keys drawn anew. They
are drawn by Tune's own variant generator before Ray starts, from ``--search-seed``: the same
command draws the same trials, so that a rerun finds the finished ones in their folders and
trains only the rest (the sweep's resume), and every drawn value is checked first.

``--scheduler asha`` stops the trials that lag behind (Tune's ``ASHAScheduler``, asynchronous
successive halving): each trial reports `METRIC`, its mean return over its last 10 episodes,
every `report_interval` steps; at each rung (``--grace-period`` steps, times
``--reduction-factor``, up to the trial's budget) a trial below the rung's top
``1 / reduction factor`` is stopped. A stopped trial keeps its model and its record as they
were at that report (``timesteps_trained`` says how far it got; `agents.experiments.tuning`),
and counts as finished.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import json
import math
from typing import Any

import numpy as np

from agents.experiments.trials import Trial

SETTINGS = ("intervention_penalty", "cost_limit", "lagrangian_lr")
"""The trial's own settings that a search may set (everything else is a hyperparameter)."""
FORMS = ("uniform", "loguniform", "randint", "choice", "grid")
METRIC = "final_return"  # the table's column of the same name: higher is better
TIME_ATTR = "timesteps"  # ASHA's clock: env steps trained
SCHEDULERS = ("none", "asha")
REPORT_EVERY = 1024  # steps between a trial's reports to Tune at most (PPO's rollout)
PROGRESS_FILE = "progress.json"  # agents.rl.ppo.PROGRESS_FILE, without importing torch


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The search's flags."""
    parser.add_argument(
        "--search",
        nargs="+",
        action="extend",
        default=[],
        metavar="KEY=SPEC",
        help="search KEY: uniform:A:B, loguniform:A:B, randint:A:B, choice:X,Y or grid:X,Y",
    )
    parser.add_argument("--samples", type=int, default=1, help="configurations to draw")
    parser.add_argument("--search-seed", type=int, default=0, help="seeds the draw")
    parser.add_argument("--scheduler", default="none", choices=SCHEDULERS)
    parser.add_argument(
        "--grace-period", type=int, default=None, help="ASHA's first rung, steps (budget/4)"
    )
    parser.add_argument("--reduction-factor", type=float, default=2.0, help="ASHA's halving")


def canonical(key: str) -> str:
    from agents.rl.algorithms import ALIASES

    return ALIASES.get(key, key)


def parse_spec(text: str) -> tuple[str, Any]:
    """``KEY=FORM:ARGS`` as ``(KEY, the Tune domain)``; a one-line ValueError otherwise."""
    from ray import tune

    key, equals, spec = text.partition("=")
    form, colon, rest = spec.partition(":")
    if not equals or not key or not colon or form not in FORMS:
        raise ValueError(f"--search {text!r}: not KEY=FORM:ARGS with FORM one of {FORMS}")
    if form in ("choice", "grid"):
        from agents.rl.algorithms import parse_value

        values = [parse_value(value) for value in rest.split(",") if value]
        if not values:
            raise ValueError(f"--search {text!r}: {form} needs values, e.g. {form}:1,2")
        return canonical(key), tune.choice(values) if form == "choice" else tune.grid_search(values)
    low, high = bounds(text, form, rest)
    if form == "randint":
        return canonical(key), tune.randint(int(low), int(high))
    make = tune.uniform if form == "uniform" else tune.loguniform
    return canonical(key), make(low, high)


def bounds(text: str, form: str, rest: str) -> tuple[float, float]:
    """The two bounds ``A:B`` of a range form, checked for it."""
    try:
        low, high = (float(value) for value in rest.split(":"))
    except ValueError:
        raise ValueError(f"--search {text!r}: {form} takes two numbers, {form}:A:B") from None
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"--search {text!r}: needs finite bounds A < B")
    if form == "loguniform" and low <= 0:
        raise ValueError(f"--search {text!r}: loguniform needs 0 < A")
    if form == "randint" and not (low.is_integer() and high.is_integer()):
        raise ValueError(f"--search {text!r}: randint takes integers, A <= n < B")
    return low, high


def search_space(specs: list[str], algorithm: str) -> dict[str, Any]:
    """The search space of the ``--search`` specs; a ValueError for a bad spec, a key given
    twice, or a key that is neither a setting nor a hyperparameter of ``algorithm``."""
    from agents.rl.algorithms import hyperparameter_names

    space: dict[str, Any] = {}
    valid = [*SETTINGS, *hyperparameter_names(algorithm)]
    for text in specs:
        key, domain = parse_spec(text)
        if key not in valid:
            (nearest,) = difflib.get_close_matches(key, valid, n=1, cutoff=0.0)
            raise ValueError(
                f"--search {key}: neither a hyperparameter of {algorithm} nor one of "
                f"{', '.join(SETTINGS)}; did you mean {nearest!r}?"
            )
        if key in space:
            raise ValueError(f"--search {key}: given twice")
        space[key] = domain
    return space


def check_space(space: dict[str, Any], algorithm: str, given: dict[str, Any]) -> None:
    """A ValueError, before Ray starts, where a value the space can draw would be refused: each
    bound of a range and each value of a choice or grid is tried (a setting against its range;
    a hyperparameter, over those ``given``, by building the model)."""
    from agents.rl.algorithms import check_buildable

    for key, domain in space.items():
        for value in probes(domain):
            try:
                if key in SETTINGS:
                    check_setting(key, value)
                else:
                    check_buildable(algorithm, {**given, key: value})
            except ValueError as error:
                raise ValueError(f"--search {key}={value!r}: {error}") from None


def probes(domain: Any) -> list[Any]:
    """The values that stand for what ``domain`` draws: its bounds, or all its values."""
    from ray.tune.search.sample import Categorical, Integer

    if isinstance(domain, dict):  # tune.grid_search
        return list(domain["grid_search"])
    if isinstance(domain, Categorical):
        return list(domain.categories)
    upper = domain.upper - 1 if isinstance(domain, Integer) else domain.upper  # randint: B open
    return [domain.lower, upper]


def check_setting(key: str, value: Any) -> None:
    """A ValueError for a value of one of `SETTINGS` that training would refuse."""
    from agents.rl.safe_rl import LAGRANGIAN_LR, PENALTY_MAX, LagrangeMultiplier
    from lanekeep_env.core import checks

    if key == "intervention_penalty":
        checks.in_range(key, value, 0.0, PENALTY_MAX, low_open=False)
    elif key == "cost_limit" and value not in ("none", None):
        LagrangeMultiplier(value, LAGRANGIAN_LR)
    elif key == "lagrangian_lr":
        LagrangeMultiplier(0.0, value)


def draw(space: dict[str, Any], samples: int, seed: int) -> list[dict[str, Any]]:
    """``samples`` configurations of ``space`` (each the grid of its grid keys), drawn by Tune's
    variant generator from ``seed``: the same for the same arguments. No space: one, empty."""
    if not space:
        return [{}]
    from ray.tune.search.variant_generator import generate_variants

    rng = np.random.default_rng(seed)  # one stream over all samples
    drawn = [spec for _ in range(samples) for _, spec in generate_variants(space, random_state=rng)]
    return [{key: plain(value) for key, value in config.items()} for config in drawn]


def plain(value: Any) -> Any:
    """A drawn value as JSON holds it (a numpy scalar as its Python number)."""
    return value.item() if isinstance(value, np.generic) else value


def sampled_trials(trials: list[Trial], configs: list[dict[str, Any]]) -> list[Trial]:
    """Each trial of the grid with each drawn configuration: its settings set (less those
    that mean nothing for it), the rest over its hyperparameters."""
    out = []
    for trial in trials:
        for config in configs:
            given = {key: value for key, value in config.items() if key not in SETTINGS}
            hyperparameters = {**trial.hyperparameters, **given}
            changed = dataclasses.replace(trial, hyperparameters=hyperparameters)
            out.append(dataclasses.replace(changed, **meaningful_settings(changed, config)))
    return out


def meaningful_settings(trial: Trial, config: dict[str, Any]) -> dict[str, Any]:
    """The drawn settings that mean something for ``trial``: no penalty without a filter, no
    dual-ascent rate without a cost limit, and the default rate as None (one name for it);
    a cost limit ``none`` (or null) is plain PPO."""
    from agents.rl.safe_rl import LAGRANGIAN_LR

    own = {key: value for key, value in config.items() if key in SETTINGS}
    if own.get("cost_limit", 0) in ("none", None):
        own["cost_limit"] = None
    if trial.filter == "none":
        own.pop("intervention_penalty", None)
    if own.get("cost_limit", trial.cost_limit) is None or own.get("lagrangian_lr") == LAGRANGIAN_LR:
        own["lagrangian_lr"] = None
    return own


def check_trials(trials: list[Trial]) -> None:
    """A ValueError, before Ray starts, for a trial that training would refuse: a setting out
    of its range, PPO's options with SAC or TD3, or hyperparameters that the algorithm does
    not take (each distinct set is built into a model, not trained)."""
    from agents.rl import algorithms

    models: dict[str, tuple[str, dict[str, Any], str | None, bool]] = {}
    for trial in trials:
        algorithms.check_safety_options(
            trial.algorithm,
            trial.cost_limit,
            trial.corrected_actions,
            trial.censored_actions,
            trial.intervention_penalty,
        )
        variant = None if trial.cost_limit is None else trial.lagrangian
        check_setting("intervention_penalty", trial.intervention_penalty)
        check_setting("cost_limit", trial.cost_limit)
        if trial.lagrangian_lr is not None:
            check_setting("lagrangian_lr", trial.lagrangian_lr)
        model = (trial.algorithm, trial.hyperparameters, variant, trial.censored_actions)
        models[json.dumps(model, sort_keys=True)] = model
    for algorithm, hyperparameters, lagrangian, censored in models.values():
        algorithms.check_buildable(algorithm, hyperparameters, lagrangian, censored)


def check_args(args: argparse.Namespace) -> None:
    """A ValueError for search flags that cannot work together."""
    if args.samples < 1:
        raise ValueError(f"--samples {args.samples}: must be >= 1")
    if args.scheduler == "none" and args.grace_period is not None:
        raise ValueError("--grace-period needs --scheduler asha")
    if args.grace_period is not None and not 1 <= args.grace_period <= args.timesteps:
        raise ValueError(f"--grace-period {args.grace_period}: must lie in [1, --timesteps]")
    if not args.reduction_factor > 1:
        raise ValueError(f"--reduction-factor {args.reduction_factor}: must be > 1")
    searched = {canonical(text.partition("=")[0]) for text in args.search}
    limits = "cost_limit" in searched or any(d is not None for d in args.cost_limits)
    if "lagrangian_lr" in searched and not limits:
        raise ValueError("--search lagrangian_lr needs a cost limit (--cost-limits)")


def scheduler_settings(args: argparse.Namespace) -> dict[str, Any] | None:
    """The arguments of ASHA for ``--scheduler asha`` (`agents.experiments.tuning.scheduler`
    builds it where Ray is imported); None: every trial runs its whole budget."""
    if args.scheduler == "none":
        return None
    return {
        "time_attr": TIME_ATTR,
        "metric": METRIC,
        "mode": "max",
        "max_t": args.timesteps,
        "grace_period": grace_period(args),
        "reduction_factor": args.reduction_factor,
    }


def grace_period(args: argparse.Namespace) -> int:
    return args.grace_period or max(1, args.timesteps // 4)


def report_interval(args: argparse.Namespace) -> int | None:
    """Steps between a trial's reports to Tune: none without a scheduler (nothing reads them);
    else at most `REPORT_EVERY`, and at least two before the first rung."""
    if args.scheduler == "none":
        return None
    return max(1, min(REPORT_EVERY, grace_period(args) // 2))
