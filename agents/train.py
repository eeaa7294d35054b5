"""Train a nominal policy (PPO, SAC or TD3) under a safety filter, or PPO-Lagrangian without one.

    python -m agents.train --filter lccbf --task track --timesteps 100000 --seed 0 --out DIR
    python -m agents.train --filter lccbf --task track --intervention-penalty 1
    python -m agents.train --filter none --task track --cost-limit 5
    python -m agents.train --algorithm sac --filter lccbf --set learning_rate=1e-4
    python -m agents.train --hyperparameters ppo.yaml --set n_steps=512

Writes ``<out>/model.zip`` and ``<out>/run.json`` (env, filter and task parameters, the seed,
safety counts during training and the learning curve) and prints the safety summary.
``--intervention-penalty c`` subtracts ``c (u_filtered - u_nominal)^2`` from each step's reward;
``--cost-limit d`` trains PPO-Lagrangian against ``d`` violating steps per episode
(``--lagrangian``: ``ppo-lag``, OmniSafe's PPOLag with a cost critic, the default, or
``shaped``, the reward shaped by λ on one critic);
``--corrected-actions`` makes PPO learn from the filtered command with its density, and
``--censored-actions`` with the probability of having executed it, the sound variant
(``agents.rl.censored``).
``--algorithm`` picks stable-baselines3's PPO (default), SAC or TD3; ``--hyperparameters FILE``
(JSON, or YAML) and ``--set KEY=VALUE`` (repeatable, over the file; a JSON literal, else a
string) set its constructor's arguments over the project's defaults
(``agents.rl.algorithms``). ``--cost-limit``, ``--corrected-actions`` and
``--censored-actions`` are PPO's alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agents.rl.cli import LAGRANGIAN_CHOICES, add_algorithm_arguments, checked_hyperparameters
from agents.rl.tasks import TASKS
from lanekeep_env.model.design import FILTER_CHOICES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--filter", default="none", choices=FILTER_CHOICES)
    add_algorithm_arguments(parser)
    parser.add_argument("--task", default="center", choices=TASKS)
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--xi", type=float, default=None, help="the car's lag (s); Table I if unset"
    )
    parser.add_argument(
        "--intervention-penalty",
        type=float,
        default=0.0,
        metavar="C",
        help="reward minus C (u_filtered - u_nominal)^2; needs a filter",
    )
    parser.add_argument(
        "--cost-limit",
        type=float,
        default=None,
        metavar="D",
        help="PPO-Lagrangian: at most D violating steps per episode",
    )
    parser.add_argument(
        "--lagrangian-lr",
        type=float,
        default=None,
        help="the multiplier's dual-ascent rate (with --cost-limit); default: "
        "agents.rl.safe_rl.LAGRANGIAN_LR",
    )
    parser.add_argument(
        "--lagrangian",
        choices=LAGRANGIAN_CHOICES,
        default=None,
        help="the variant (with --cost-limit): ppo-lag, OmniSafe's PPOLag with a cost critic "
        "(default), or shaped, the reward shaped by lambda on one critic (RCPO-style)",
    )
    parser.add_argument(
        "--corrected-actions",
        action="store_true",
        help="store the filtered command as the action taken, with its density; needs a filter",
    )
    parser.add_argument(
        "--censored-actions",
        action="store_true",
        help="store the filtered command with the probability of having executed it (the "
        "sound variant of --corrected-actions); needs a filter",
    )
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument(
        "--subproc", action="store_true", help="SubprocVecEnv instead of DummyVecEnv"
    )
    parser.add_argument("--tensorboard", default=None, help="TensorBoard log dir")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="default: results/models/<run name>, e.g. track_lccbf_c1_s0 (agents.rl.runs)",
    )
    args = parser.parse_args(argv)
    if args.timesteps < 1 or args.n_envs < 1:
        parser.error("--timesteps and --n-envs must be positive")
    needs_filter = {
        "--intervention-penalty": args.intervention_penalty,
        "--corrected-actions": args.corrected_actions,
        "--censored-actions": args.censored_actions,
    }
    given = [flag for flag, value in needs_filter.items() if value]
    if args.filter == "none" and given:
        parser.error(f"{' and '.join(given)} need{'s' * (len(given) == 1)} a --filter")
    for flag in ("lagrangian_lr", "lagrangian"):
        if getattr(args, flag) is not None and args.cost_limit is None:
            parser.error(f"--{flag.replace('_', '-')} needs --cost-limit")
    if args.cost_limit is not None and args.lagrangian is None:
        args.lagrangian = LAGRANGIAN_CHOICES[0]
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: seeds are integers >= 0")
    try:  # every number as train() would check it, before anything is built
        from agents.rl import algorithms
        from agents.rl.ppo import make_env
        from agents.rl.runs import check_out_place
        from agents.rl.safe_rl import LagrangeMultiplier

        if args.out is not None:
            check_out_place(args.out)
        algorithms.check_safety_options(
            args.algorithm,
            args.cost_limit,
            args.corrected_actions,
            args.censored_actions,
            args.intervention_penalty,
        )
        args.hyperparameters = checked_hyperparameters(args, args.lagrangian, args.censored_actions)
        if args.cost_limit is not None:
            rate = [] if args.lagrangian_lr is None else [args.lagrangian_lr]
            LagrangeMultiplier(args.cost_limit, *rate)
        make_env(
            args.filter,
            args.task,
            intervention_penalty=args.intervention_penalty,
            **({} if args.xi is None else {"xi": args.xi}),
        ).reset(seed=0)
    except ValueError as error:
        parser.error(str(error))
    return args


def main(args: argparse.Namespace) -> None:
    from agents.rl.ppo import require_tensorboard, safety_summary, train
    from agents.rl.runs import run_name
    from agents.rl.safe_rl import LAGRANGIAN_LR

    if args.tensorboard is not None:
        require_tensorboard()  # before any training
    name = run_name(
        args.task,
        args.filter,
        args.seed,
        args.intervention_penalty,
        args.cost_limit,
        args.corrected_actions,
        args.xi,
        args.algorithm,
        args.hyperparameters,
        None if args.lagrangian_lr == LAGRANGIAN_LR else args.lagrangian_lr,
        args.lagrangian,
        args.censored_actions,
    )
    out = args.out or Path("results/models") / name
    given = {"xi": args.xi, "lagrangian_lr": args.lagrangian_lr, "lagrangian": args.lagrangian}
    options = {key: value for key, value in given.items() if value is not None}
    train(
        out,
        filter=args.filter,
        task=args.task,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        subproc=args.subproc,
        tensorboard=args.tensorboard,
        progress_bar=not args.no_progress,
        intervention_penalty=args.intervention_penalty,
        cost_limit=args.cost_limit,
        corrected_actions=args.corrected_actions,
        censored_actions=args.censored_actions,
        algorithm=args.algorithm,
        hyperparameters=args.hyperparameters,
        **options,
    )
    print(f"wrote {out / 'model.zip'} and {out / 'run.json'}")
    print(safety_summary(json.loads((out / "run.json").read_text())))


if __name__ == "__main__":
    try:
        main(parse_args())
    except ImportError as error:  # a missing extra: named in one line, not a traceback
        raise SystemExit(f"error: {error}") from None
