"""Nominal policies trained under a safety filter: PPO, or SAC or TD3 (stable-baselines3; the
`rl` extra; `agents.rl.algorithms` holds the algorithms and their settings).

[make_env][agents.rl.stack.make_env] stacks the env for training: the filter innermost on
LaneKeepLag-v0, so that it sees physical commands and the true state; then the task; then the
action rescaled to `[-1, 1]` for the algorithm; then stable-baselines3's `Monitor`.
[train][agents.rl.ppo.train] trains and saves `model.zip` with `run.json` (env, filter and task
parameters, algorithm and hyperparameters, seed, safety counts, learning curve);
[load][agents.rl.policy.load] returns a policy with `predict` that `scripts/evaluate.py` accepts.

Task defaults: `dt = 0.05` s (200 steps per 10 s episode, an RL-friendly horizon) and initial
states from S_lc ∩ S~, so that training under LCCBF starts inside its safe set. The period lies
inside the sampled LCCBF filter's rule `min(xi, l/V)/2` (0.135 s at Table I), a rule drawn from
measured periods, not a guarantee: what the sampled filter proves is `h_lc >= 0` at the sample
instants while it is feasible, on its model; between samples it is measured.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

from lanekeep_env.core import extras

try:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "RL training (stable-baselines3 and torch)", error) from error

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0, also in subprocesses)
from agents.reporting.files import check_out_folder, write_text_atomic
from agents.rl import algorithms
from agents.rl.callbacks import (
    CorrectedActionCallback,
    LagrangianCallback,
    ProgressCallback,
    SafetyCallback,
)
from agents.rl.censored import CensoredActionCallback
from agents.rl.policy import TrainedPolicy, load  # noqa: F401  (re-exported)
from agents.rl.ppo_lagrangian import PPOLagrangian
from agents.rl.runs import run_name
from agents.rl.safe_rl import (
    LAGRANGIAN_LR,
    LAGRANGIANS,
    LagrangeMultiplier,
    LagrangianReward,
)
from agents.rl.stack import TASK_DEFAULTS, make_env, make_task_env  # noqa: F401  (re-exported)
from lanekeep_env.core import checks
from lanekeep_env.core.limits import DEFAULT_DELTA_MAX, steering_limit
from lanekeep_env.envs import records

PPO_SETTINGS: dict[str, Any] = algorithms.DEFAULTS["ppo"]
"""PPO's settings where a run gives none (`agents.rl.algorithms.DEFAULTS` holds all three)."""
PPO = algorithms.PPO  # stable-baselines3's class, where callers of this module have found it
OFF_POLICY_WINDOW = 1024  # steps between safety logs of SAC and TD3: PPO's rollout
PROGRESS_EVERY = 1024
PROGRESS_FILE = "progress.json"
"""A run's record so far, beside the model of that moment (`train`'s `progress`)."""


def train(
    out: Path,
    filter: str = "none",
    task: str = "center",
    timesteps: int = 100_000,
    seed: int = 0,
    n_envs: int = 1,
    subproc: bool = False,
    tensorboard: str | None = None,
    progress_bar: bool = False,
    intervention_penalty: float = 0.0,
    cost_limit: float | None = None,
    lagrangian_lr: float = LAGRANGIAN_LR,
    lagrangian: str = LAGRANGIANS[0],
    corrected_actions: bool = False,
    censored_actions: bool = False,
    algorithm: str = "ppo",
    hyperparameters: dict[str, Any] | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
    progress_every: int = PROGRESS_EVERY,
    **env_kwargs: Any,
) -> BaseAlgorithm:
    """Train the algorithm on the task under the filter, save `out/model.zip` and `out/run.json`.

    `intervention_penalty` (c) subtracts `c (u_filtered - u_nominal)^2` from each reward;
    `cost_limit` (violating steps per episode) trains PPO-Lagrangian, the variant
    `lagrangian`, with dual-ascent rate `lagrangian_lr`; `corrected_actions` stores the
    filtered command as the action taken (`agents.rl.safe_rl`, `agents.rl.callbacks`). The
    TensorBoard run is named by `agents.rl.runs.run_name`.

    Args:
        out: the folder of the run, made if missing; `model.zip` and `run.json` go there.
        filter: `"none"` or a filter's barrier: `"cbf"`, `"lccbf"`, `"bscbf"`, `"hocbf"`.
        task: `"center"` or `"track"`.
        timesteps: the training budget, in env steps over all copies.
        seed: seeds the algorithm and the envs.
        n_envs: the number of env copies the algorithm collects from.
        subproc: run the copies in subprocesses (`SubprocVecEnv`) when `n_envs > 1`.
        tensorboard: a folder for TensorBoard logs (needs tensorboard), or None.
        progress_bar: show stable-baselines3's progress bar.
        intervention_penalty: `c` of the penalty `c (u_filtered - u_nominal)^2` per step; needs
            a filter.
        cost_limit: the cost budget `d` of PPO-Lagrangian, violating steps per episode; None
            for plain PPO. PPO only.
        lagrangian_lr: Adam's step size on the multiplier (default 0.035).
        lagrangian: with a cost limit, `"ppo-lag"` (default: OmniSafe's PPOLag, a cost critic,
            `agents.rl.ppo_lagrangian`) or `"shaped"` (the reward shaped by λ on one critic,
            RCPO-style; `agents.rl.safe_rl`).
        corrected_actions: store the filtered command as the action taken, with its density
            (`agents.rl.callbacks.CorrectedActionCallback`); needs a filter. PPO only.
        censored_actions: store it with the probability of having executed it
            (`agents.rl.censored`, the sound variant); needs a filter. PPO only.
        algorithm: `"ppo"`, `"sac"` or `"td3"` (`agents.rl.algorithms`).
        hyperparameters: the algorithm's constructor arguments over the project's defaults
            (`agents.rl.algorithms.DEFAULTS`), as JSON values; both are recorded.
        progress: called with the run's record so far every `progress_every` steps (once an
            episode has ended), just after that record and its model are saved as
            `out/progress.json` and `out/model.zip`: a scheduler that stops the run there can
            keep them (`agents.sweep --scheduler asha`). None: no snapshots.
        progress_every: the fewest steps between two calls of `progress`.
        **env_kwargs: LaneKeepLag-v0's arguments (units as there), over the task's defaults;
            recorded in `run.json`.

    Returns:
        The trained stable-baselines3 model.

    Raises:
        ValueError: an intervention penalty or corrected actions without a filter, the cost
            limit or corrected actions with SAC or TD3, an unknown Lagrangian variant, an
            unknown algorithm or hyperparameter,
            an unknown filter or task, env arguments that `run.json` cannot record, or an `out`
            that is a file or cannot be written.
        TypeError: an `out` that is not a path.
        ImportError: `tensorboard` is given and tensorboard is not installed.
    """
    import torch

    if tensorboard is not None:
        require_tensorboard()
    needs_filter = {
        "intervention_penalty": intervention_penalty,
        "corrected_actions": corrected_actions,
        "censored_actions": censored_actions,
    }
    if filter == "none" and any(needs_filter.values()):  # before any subprocess
        named = ", ".join(f"{key}={value!r}" for key, value in needs_filter.items() if value)
        raise ValueError(f"{named}: need a filter (filter='none')")
    algorithms.check_safety_options(
        algorithm, cost_limit, corrected_actions, censored_actions, intervention_penalty
    )
    checks.choice("lagrangian", lagrangian, LAGRANGIANS)
    variant = None if cost_limit is None else lagrangian
    given = dict(hyperparameters or {})
    algorithms.check_lagrangian(variant, given)
    settings = algorithms.effective_hyperparameters(algorithm, given)
    # The record of the run, checked before any work: a finished run is never lost to it.
    recorded = records.recorded_kwargs({**TASK_DEFAULTS[task], **env_kwargs}, "run.json")
    multiplier = None if cost_limit is None else LagrangeMultiplier(cost_limit, lagrangian_lr)
    shaping = multiplier if variant == "shaped" else None  # the shaped variant's λ
    dual = {"cost_limit": cost_limit, "lagrangian_lr": lagrangian_lr}  # PPOLagrangian's own
    torch.set_num_threads(1)
    factory = partial(
        make_env, filter=filter, task=task, intervention_penalty=intervention_penalty, **env_kwargs
    )
    venv = training_envs(factory, n_envs, subproc, seed, shaping)
    try:  # the model first: a value it refuses stops the run before its folder is made
        model = algorithms.build_model(
            algorithm,
            venv,
            settings,
            lagrangian=dual if variant == "ppo-lag" else None,
            censored=censored_actions,
            seed=seed,
            tensorboard_log=tensorboard,
            verbose=0,
        )
        out = check_out_folder(out)  # where the run goes, made last: nothing left behind
    except BaseException:
        venv.close()
        raise
    on_policy = algorithms.is_on_policy(algorithm)
    safety = SafetyCallback(window=0 if on_policy else OFF_POLICY_WINDOW)
    extra = safe_rl_callbacks(shaping, corrected_actions, censored_actions, env_kwargs)
    dual_rate = None if cost_limit is None or lagrangian_lr == LAGRANGIAN_LR else lagrangian_lr
    name = run_name(
        task,
        filter,
        seed,
        intervention_penalty,
        cost_limit,
        corrected_actions,
        env_kwargs.get("xi"),
        algorithm,
        given,
        dual_rate,
        variant,
        censored_actions,
    )
    started = time.perf_counter()

    def record() -> dict[str, Any]:  # the run's record as it stands
        seconds = {"train_seconds": time.perf_counter() - started}
        progress = {"timesteps_trained": model.num_timesteps, **seconds}
        return {**run, **progress, **curves(safety, extra, model)}

    def snapshot() -> None:
        assert progress is not None  # the callback is there only with it
        now = record()
        save(out, model, now, PROGRESS_FILE)
        progress(now)

    snapshots = [] if progress is None else [ProgressCallback(snapshot, progress_every)]
    run = {
        "filter": filter,
        "task": task,
        "seed": seed,
        "timesteps": timesteps,
        "n_envs": n_envs,
        "env_kwargs": recorded,
        "algorithm": algorithm,
        "hyperparameters": settings,
        "hyperparameter_overrides": json.loads(json.dumps(given)),  # what names the run
        **({"ppo": settings} if algorithm == "ppo" else {}),  # the key that older readers read
        "intervention_penalty": intervention_penalty,
        "cost_limit": cost_limit,
        "lagrangian_lr": None if cost_limit is None else lagrangian_lr,
        "lagrangian": variant,
        "ppo_lagrangian": model.own_settings() if isinstance(model, PPOLagrangian) else None,
        "corrected_actions": corrected_actions,
        "censored_actions": censored_actions,
    }
    model.learn(
        total_timesteps=timesteps,
        callback=CallbackList([safety, *extra, *snapshots]),
        progress_bar=progress_bar,
        tb_log_name=name,
    )
    venv.close()
    save(out, model, record())
    (out / PROGRESS_FILE).unlink(missing_ok=True)  # run.json holds it all now
    return model


def training_envs(
    factory: Any, n_envs: int, subproc: bool, seed: int, multiplier: LagrangeMultiplier | None
) -> VecEnv:
    """`n_envs` copies of the training stack, seeded, in subprocesses if asked; rewards
    shaped by the Lagrange multiplier where there is one."""
    venv: VecEnv = (SubprocVecEnv if subproc and n_envs > 1 else DummyVecEnv)([factory] * n_envs)
    venv.seed(seed)
    return venv if multiplier is None else LagrangianReward(venv, multiplier)


def safe_rl_callbacks(
    multiplier: LagrangeMultiplier | None,
    corrected_actions: bool,
    censored_actions: bool,
    env_kwargs: dict[str, Any],
) -> list[BaseCallback]:
    """The callbacks of the shaped Lagrangian's dual ascent and of learning from corrected
    actions (relabelled or censored)."""
    callbacks: list[BaseCallback] = [] if multiplier is None else [LagrangianCallback(multiplier)]
    u_max = steering_limit(env_kwargs.get("delta_max", DEFAULT_DELTA_MAX))
    if corrected_actions:
        callbacks.append(CorrectedActionCallback(u_max))
    if censored_actions:
        callbacks.append(CensoredActionCallback(u_max))
    return callbacks


def curves(
    safety: SafetyCallback, extra: list[BaseCallback], model: BaseAlgorithm
) -> dict[str, Any]:
    """The run's safety counts and curves for `run.json`; λ's curve of either Lagrangian."""
    record: dict[str, Any] = {
        "safety": safety.counter.summary(),
        "learning_curve": safety.curve,
        "cost_curve": safety.cost_curve,
        "violations_curve": safety.violations_curve,
    }
    for callback in extra:
        if isinstance(callback, LagrangianCallback):
            record["lagrange_multiplier_curve"] = callback.curve
    if isinstance(model, PPOLagrangian):
        record["lagrange_multiplier_curve"] = model.multiplier_curve
    return record


def save(out: Path, model: BaseAlgorithm, run: dict[str, Any], name: str = "run.json") -> None:
    """`model.zip`, then `run.json` (or `name`): a folder with `run.json` holds a finished run
    (an interrupted sweep trusts it), so that file is written last, whole."""
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "model.zip")
    write_text_atomic(out / name, json.dumps(run, indent=1, default=float))


def safety_summary(run: dict[str, Any]) -> str:
    """One line: violating steps and episodes during training, and the filter's active rate."""
    s = run["safety"]
    line = (
        f"safety during training: {s['violation_steps']} of {s['steps']} steps out of the lane; "
        f"{s['violation_episodes']} of {s['episodes']} episodes left it"
    )
    if run["filter"] != "none":
        line += f"; {run['filter']} active in {s['filter_active_rate']:.1%} of steps"
    if run.get("lagrange_multiplier_curve"):
        line += f"; final lambda {run['lagrange_multiplier_curve'][-1][1]:.3g}"
    return line


def require_tensorboard() -> None:
    """An ImportError naming the extra, unless tensorboard (for `--tensorboard`) is there."""
    try:
        import tensorboard  # noqa: F401
    except ImportError as error:
        message = "--tensorboard needs tensorboard: pip install 'lanekeep-lag[rl]'"
        raise ImportError(message) from error
