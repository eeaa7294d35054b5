"""Train a PPO nominal policy under a safety filter.

    python -m agents.train --filter lccbf --task track --timesteps 100000 --seed 0 --out DIR

Writes ``<out>/model.zip`` and ``<out>/run.json`` (env, filter and task parameters, the seed,
safety counts during training and the learning curve).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.tasks import TASKS
from wrappers import FILTERS


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--filter", default="none", choices=("none", *FILTERS))
    parser.add_argument("--task", default="center", choices=TASKS)
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--xi", type=float, default=None, help="the car's lag (s); Table I if unset"
    )
    parser.add_argument("--n-envs", type=int, default=1)
    parser.add_argument(
        "--subproc", action="store_true", help="SubprocVecEnv instead of DummyVecEnv"
    )
    parser.add_argument("--tensorboard", default=None, help="TensorBoard log dir")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--out", type=Path, default=None,
        help="default: results/models/<task>_<filter>_s<seed>",
    )
    args = parser.parse_args()
    if args.timesteps < 1 or args.n_envs < 1:
        parser.error("--timesteps and --n-envs must be positive")
    return args


def main(args: argparse.Namespace) -> None:
    from agents.ppo import require_tensorboard, train

    if args.tensorboard is not None:
        require_tensorboard()  # before any training
    out = args.out or Path("results/models") / f"{args.task}_{args.filter}_s{args.seed}"
    env_kwargs = {} if args.xi is None else {"xi": args.xi}
    train(
        out, filter=args.filter, task=args.task, timesteps=args.timesteps, seed=args.seed,
        n_envs=args.n_envs, subproc=args.subproc, tensorboard=args.tensorboard,
        progress_bar=not args.no_progress, **env_kwargs,
    )  # fmt: skip
    print(f"wrote {out / 'model.zip'} and {out / 'run.json'}")


if __name__ == "__main__":
    main(parse_args())
