"""The stable-baselines3 algorithms a nominal policy can be trained with, and their settings.

`ALGORITHMS` names them: PPO (on-policy), SAC and TD3 (off-policy); the action space of the
training stack is continuous, `Box(-1, 1)`, which all three take. `DEFAULTS` holds the
project's settings of each (the rest are stable-baselines3's own defaults); a run's
hyperparameters are those, updated key by key with what was given (a given `policy_kwargs`
replaces the default one whole).

Hyperparameters come from a JSON or YAML file (`read_hyperparameters`) and/or `key=value`
assignments (`parse_assignment`), and are checked (`check_hyperparameters`) before anything
trains: an unknown key is refused on one line that names the nearest valid one. Values are JSON
values; two are turned into what stable-baselines3 takes (`model_kwargs`): `action_noise`, a
number, is the standard deviation of Gaussian exploration noise in the `[-1, 1]` action units
(SAC and TD3); a list `train_freq` such as `[1, "episode"]` is a tuple.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from lanekeep_env.core import extras

try:
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.noise import NormalActionNoise
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
except ImportError as error:  # the `rl` extra is not installed
    raise extras.missing("rl", "the RL algorithms (stable-baselines3 and torch)", error) from error

from agents.rl.censored import CensoredPolicy, CensoredRolloutBuffer
from agents.rl.ppo_lagrangian import PPOLagrangian
from agents.rl.safe_rl import LAGRANGIANS

ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
SMALL_NET = {"net_arch": [64, 64]}  # one size for every algorithm: comparable, fast on a CPU
DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 1024, "batch_size": 128, "policy_kwargs": SMALL_NET},
    # A replay buffer of a whole 100k-step run; exploration noise as the rl-zoo gives TD3.
    "sac": {"buffer_size": 100_000, "learning_starts": 1000, "policy_kwargs": SMALL_NET},
    "td3": {
        "buffer_size": 100_000,
        "learning_starts": 1000,
        "action_noise": 0.1,
        "policy_kwargs": SMALL_NET,
    },
}
"""The project's settings of each algorithm, under what a run gives (`--hyperparameters`,
`--set`); stable-baselines3's own defaults for the rest."""
ALIASES = {"lr": "learning_rate"}
"""Short names that `given_hyperparameters` (and the sweep's `--search`) take for a key."""
SET_BY_TRAINING = ("policy", "env", "seed", "tensorboard_log", "verbose", "_init_setup_model")
"""Constructor arguments that `agents.rl.ppo.train` sets itself: not hyperparameters."""
ON_POLICY_ONLY = {
    "cost_limit": "PPO-Lagrangian's dual ascent steps λ once per on-policy rollout, and a "
    "replay buffer would keep rewards shaped by old multipliers",
    "corrected_actions": "it rewrites PPO's rollout buffer and its log-probabilities",
    "censored_actions": "it rewrites PPO's rollout buffer and its log-probabilities",
}


def algorithm_class(algorithm: str) -> type[BaseAlgorithm]:
    """The stable-baselines3 class of `algorithm`, or a ValueError naming the choices."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm={algorithm!r}: must be one of {', '.join(ALGORITHMS)}")
    return ALGORITHMS[algorithm]


def is_on_policy(algorithm: str) -> bool:
    return issubclass(algorithm_class(algorithm), OnPolicyAlgorithm)


def hyperparameter_names(algorithm: str) -> list[str]:
    """The keyword arguments of the algorithm's constructor that a run may set."""
    parameters = inspect.signature(algorithm_class(algorithm).__init__).parameters
    return [name for name in parameters if name not in ("self", *SET_BY_TRAINING)]


def check_hyperparameters(algorithm: str, hyperparameters: Mapping[str, Any]) -> None:
    """A one-line ValueError for the first key that `algorithm` does not take, naming the
    nearest one it does."""
    valid = hyperparameter_names(algorithm)
    for key in hyperparameters:
        if key in SET_BY_TRAINING:
            raise ValueError(f"{key!r}: set by the training run itself, not a hyperparameter")
        if key not in valid:
            (nearest,) = difflib.get_close_matches(key, valid, n=1, cutoff=0.0)
            raise ValueError(
                f"{key!r}: not a hyperparameter of {algorithm}; did you mean {nearest!r}?"
            )


def check_lagrangian(lagrangian: str | None, hyperparameters: Mapping[str, Any]) -> None:
    """A ValueError for a Lagrangian variant that is not one, or for PPO's per-minibatch
    advantage normalisation with the cost-critic variant (it would undo its ``1/(1 + λ)``)."""
    if lagrangian is None:
        return
    if lagrangian not in LAGRANGIANS:
        raise ValueError(f"lagrangian={lagrangian!r}: must be one of {', '.join(LAGRANGIANS)}")
    if lagrangian == "ppo-lag" and hyperparameters.get("normalize_advantage", False):
        raise ValueError(
            "normalize_advantage=True: lagrangian 'ppo-lag' standardises the reward advantage "
            "over the rollout itself (use lagrangian 'shaped' for PPO's own normalisation)"
        )


def check_safety_options(
    algorithm: str,
    cost_limit: float | None,
    corrected: bool,
    censored: bool = False,
    intervention_penalty: float = 0.0,
) -> None:
    """A ValueError for the on-policy PPO options with an off-policy algorithm, for both ways
    of learning from the corrected action at once, or for censored actions beside the
    intervention penalty (`agents.rl.censored`: its gradient is unbiased only for a reward
    that depends on the executed command alone, and the penalty depends on the sample)."""
    if corrected and censored:
        raise ValueError("corrected_actions and censored_actions: one or the other, not both")
    if censored and intervention_penalty:
        raise ValueError(
            f"censored_actions with intervention_penalty={intervention_penalty!r}: the penalty "
            "depends on the policy's sample, which the censored likelihood does not see, so "
            "its gradient would be biased"
        )
    given = {
        "cost_limit": cost_limit is not None,
        "corrected_actions": corrected,
        "censored_actions": censored,
    }
    for option, why in ON_POLICY_ONLY.items():
        if given[option] and not is_on_policy(algorithm):
            raise ValueError(f"{option} needs PPO (on-policy), not {algorithm}: {why}")


def effective_hyperparameters(algorithm: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The project's defaults for `algorithm`, updated with `given` (checked first)."""
    check_hyperparameters(algorithm, given)
    return json.loads(json.dumps({**DEFAULTS[algorithm], **given}))  # a copy, as JSON holds it


def model_kwargs(hyperparameters: Mapping[str, Any]) -> dict[str, Any]:
    """The constructor's keyword arguments for JSON hyperparameters (see the module)."""
    kwargs = copy.deepcopy(dict(hyperparameters))  # SAC writes into its policy_kwargs
    if isinstance(kwargs.get("action_noise"), (int, float)):
        sigma = float(kwargs["action_noise"])
        kwargs["action_noise"] = NormalActionNoise(np.zeros(1), np.full(1, sigma))
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs


def model_class(algorithm: str, lagrangian: str | None = None) -> type[BaseAlgorithm]:
    """The class a run's model is: `PPOLagrangian` for PPO with ``lagrangian="ppo-lag"``
    (what `agents.rl.ppo.train` builds for a cost limit), else the algorithm's own."""
    if lagrangian == "ppo-lag":
        if algorithm != "ppo":
            raise ValueError(f"lagrangian='ppo-lag' needs PPO, not {algorithm}")
        return PPOLagrangian
    return algorithm_class(algorithm)


def build_model(
    algorithm: str,
    env: Any,
    hyperparameters: Mapping[str, Any],
    lagrangian: dict[str, Any] | None = None,
    censored: bool = False,
    **options: Any,
) -> BaseAlgorithm:
    """The untrained model on `env` (`options`: seed, tensorboard_log, verbose), or a
    ValueError that names the algorithm where stable-baselines3 refuses a value. With
    `lagrangian` (`PPOLagrangian`'s own arguments: ``cost_limit``, ``lagrangian_lr``) it is
    PPO-Lagrangian; `censored` gives PPO the policy and the buffer of `agents.rl.censored`."""
    cls = model_class(algorithm, None if lagrangian is None else "ppo-lag")
    options = {**options, **(lagrangian or {})}
    policy: Any = "MlpPolicy"
    if censored:
        policy, options["rollout_buffer_class"] = CensoredPolicy, CensoredRolloutBuffer
    try:
        return cls(policy, env, **model_kwargs(hyperparameters), **options)
    except (TypeError, ValueError, AssertionError, KeyError) as error:
        raise ValueError(
            f"{algorithm} refuses its hyperparameters {dict(hyperparameters)}: "
            f"{type(error).__name__}: {error}"
        ) from None


def recorded_lagrangian(run: Mapping[str, Any]) -> str | None:
    """A run record's Lagrangian variant: None without a cost limit; ``"shaped"`` for a record
    with one written before there were two variants."""
    if run.get("cost_limit") is None:
        return None
    return str(run.get("lagrangian") or "shaped")


def recorded_algorithm(run: Mapping[str, Any]) -> tuple[str, dict[str, Any]]:
    """A run record's algorithm and hyperparameters; records written before there was a
    choice hold neither and are PPO's, with their settings under `ppo`."""
    algorithm = run.get("algorithm", "ppo")
    return algorithm, dict(run.get("hyperparameters", run.get("ppo", DEFAULTS["ppo"])))


def parse_value(text: str) -> Any:
    """A JSON literal (`1e-4`, `512`, `true`, `[64, 64]`, `null`), else the string itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """`key=value` as `(key, value)`, the value by `parse_value`; a ValueError otherwise."""
    key, equals, value = text.partition("=")
    if not equals or not key.strip():
        raise ValueError(f"{text!r}: not key=value (e.g. learning_rate=1e-4)")
    return key.strip(), parse_value(value)


def read_hyperparameters(path: Path) -> dict[str, Any]:
    """The mapping of hyperparameters in a JSON file, or a YAML one (`.yaml`, `.yml`; needs
    PyYAML, which ray installs); a ValueError naming the file for anything else."""
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise ValueError(f"{path}: cannot read it ({error.strerror})") from None
    if Path(path).suffix.lower() in (".yaml", ".yml"):
        try:
            import yaml  # type: ignore[import-untyped]
        except ImportError as error:
            raise ImportError(f"{path}: a YAML file needs PyYAML: pip install pyyaml") from error
        try:
            loaded = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"{path}: not YAML ({' '.join(str(error).split())})") from None
        if isinstance(loaded, dict):  # YAML 1.1 reads 3e-4 as a string; JSON reads it as 0.0003
            loaded = {k: parse_value(v) if isinstance(v, str) else v for k, v in loaded.items()}
    else:
        try:
            loaded = json.loads(text)
        except ValueError as error:
            raise ValueError(f"{path}: not JSON ({error})") from None
    if not isinstance(loaded, dict) or not all(isinstance(key, str) for key in loaded):
        raise ValueError(f"{path}: must hold a mapping of hyperparameter names to values")
    return loaded


def given_hyperparameters(file: Path | None, assignments: list[str]) -> dict[str, Any]:
    """The file's hyperparameters (if any), then each `key=value` over them; `ALIASES` are
    replaced by the names they stand for."""
    given = {} if file is None else read_hyperparameters(file)
    given |= dict(parse_assignment(text) for text in assignments)
    return {ALIASES.get(key, key): value for key, value in given.items()}


def check_buildable(
    algorithm: str,
    hyperparameters: Mapping[str, Any],
    lagrangian: str | None = None,
    censored: bool = False,
) -> None:
    """A ValueError where the hyperparameters are unknown or stable-baselines3 refuses their
    values: the model the run would train (PPO-Lagrangian's for ``lagrangian="ppo-lag"``, with
    the censored policy for `censored`) is built, not trained, on one env of the training
    stack (a fraction of a second), so that a bad value stops a command before it trains
    anything or makes its folder."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.rl.stack import make_env

    check_lagrangian(lagrangian, hyperparameters)
    dual = {"cost_limit": 0.0} if lagrangian == "ppo-lag" else None
    venv = DummyVecEnv([make_env])
    try:
        settings = effective_hyperparameters(algorithm, hyperparameters)
        build_model(algorithm, venv, settings, lagrangian=dual, censored=censored)
    finally:
        venv.close()
