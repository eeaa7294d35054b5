"""Train one of OmniSafe's algorithms on LaneKeepLag's track task, and export its policy.

Runs in OmniSafe's own environment (``make omnisafe-env``; ``scripts/omnisafe_benchmark.py``
calls it there):

    .venv-omnisafe/bin/python integrations/omnisafe/train.py --algo PPOLag --seed 0 \\
        --steps 100000 --cost-limit 2 --out results/omnisafe/PPOLag_d2_s0

The settings that the project's PPO has are matched (`MATCHED`): a rollout (OmniSafe's epoch)
of 1024 steps, 10 update passes in minibatches of 128, no observation, reward or cost
normalisation, one env, one torch thread, λ from 0.001 and the cost limit ``d``. The rest are
OmniSafe's defaults for the algorithm (its ``<algo>.yaml``); ``config.json`` in the run's folder
records them all.

Writes to ``--out``: ``run.json`` (the settings, and the steps, the cost and the seconds of
training), ``policy.npz`` (the actor's mean network, layer by layer, and its
activation: the deterministic policy, in the action units ``[-1, 1]``), ``progress.csv``
(OmniSafe's log, one row an epoch: ``TotalEnvSteps``, ``Metrics/EpRet``, ``Metrics/EpCost``,
...) and ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the project, not installed here

try:
    import omnisafe
except ImportError:
    raise SystemExit(
        "omnisafe is not installed here: run this with .venv-omnisafe/bin/python "
        "(make omnisafe-env builds it)"
    ) from None

from integrations.omnisafe.lanekeep_cmdp import TALLY  # registers the env ids
from integrations.omnisafe.task import ALGORITHMS, ROLLOUT

PASSES, MINIBATCH = 10, 128  # the project's PPO: n_epochs, batch_size


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", required=True, choices=list(ALGORITHMS))
    parser.add_argument("--env", default="LaneKeepLagTrack-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--steps", type=int, default=100_000, help="rounded down to whole 1024-step epochs"
    )
    parser.add_argument("--cost-limit", type=float, default=2.0, help="violating steps an episode")
    parser.add_argument("--out", type=Path, required=True, help="the run's folder")
    args = parser.parse_args()
    if args.steps < ROLLOUT:
        parser.error(f"--steps {args.steps}: at least one epoch, {ROLLOUT} steps")
    if not 0 <= args.cost_limit < float("inf"):
        parser.error(f"--cost-limit {args.cost_limit}: a finite number >= 0")
    return args


def matched_settings(algo: str, seed: int, steps: int, cost_limit: float, log_dir: Path) -> dict:
    """OmniSafe's ``custom_cfgs``: the settings matched to the project's PPO (see the module)."""
    algo_cfgs: dict[str, Any] = {
        "steps_per_epoch": ROLLOUT,
        "update_iters": PASSES,
        "batch_size": MINIBATCH,
        "obs_normalize": False,
        "reward_normalize": False,
        "cost_normalize": False,
    }
    settings: dict[str, Any] = {
        "seed": seed,
        "train_cfgs": {
            "total_steps": steps,
            "vector_env_nums": 1,
            "parallel": 1,
            "torch_threads": 1,
            "device": "cpu",
        },
        "algo_cfgs": algo_cfgs,
        "logger_cfgs": {"log_dir": str(log_dir), "use_tensorboard": False, "use_wandb": False},
    }
    if ALGORITHMS[algo] == "lagrange_cfgs":
        settings["lagrange_cfgs"] = {"cost_limit": cost_limit, "lagrangian_multiplier_init": 0.001}
    else:  # CPO, PCPO: the limit is one of the algorithm's own settings
        algo_cfgs["cost_limit"] = cost_limit
    return settings


def export_policy(run_dir: Path, out: Path) -> None:
    """The last saved actor's mean network as ``policy.npz``: ``weight_<i>``, ``bias_<i>`` of
    its linear layers in order, and ``activation``."""
    saved = sorted(run_dir.glob("torch_save/epoch-*.pt"), key=lambda p: int(p.stem.split("-")[1]))
    state = torch.load(saved[-1], map_location="cpu")["pi"]
    layers = sorted({int(k.split(".")[1]) for k in state if k.startswith("mean.")})
    arrays = {}
    for i, index in enumerate(layers):
        arrays[f"weight_{i}"] = state[f"mean.{index}.weight"].numpy()
        arrays[f"bias_{i}"] = state[f"mean.{index}.bias"].numpy()
    np.savez(out / "policy.npz", activation=np.array("tanh"), **arrays)


def main(args: argparse.Namespace) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    log_dir = args.out / "omnisafe"
    settings = matched_settings(args.algo, args.seed, args.steps, args.cost_limit, log_dir)
    started = time.perf_counter()
    agent = omnisafe.Agent(args.algo, args.env, custom_cfgs=settings)
    agent.learn()
    (run_dir,) = [p for p in log_dir.glob("*/seed-*") if p.is_dir()]
    export_policy(run_dir, args.out)
    for name in ("progress.csv", "config.json"):
        shutil.copy(run_dir / name, args.out / name)
    seconds = time.perf_counter() - started
    record = {
        "algo": args.algo,
        "seed": args.seed,
        "steps": args.steps,
        "cost_limit": args.cost_limit,
    }
    record |= {"train_steps": TALLY["steps"], "train_cost": TALLY["cost"], "train_seconds": seconds}
    (args.out / "run.json").write_text(json.dumps(record, indent=1))
    print(f"wrote {args.out / 'policy.npz'}, progress.csv and run.json")


if __name__ == "__main__":
    main(parse_args())
