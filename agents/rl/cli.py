"""The flags that pick an algorithm and its hyperparameters, shared by ``agents.train`` and
``agents.sweep``: ``--algorithm``, ``--hyperparameters FILE`` and ``--set KEY=VALUE``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

ALGORITHM_CHOICES = ("ppo", "sac", "td3")  # agents.rl.algorithms.ALGORITHMS, without torch
LAGRANGIAN_CHOICES = ("ppo-lag", "shaped")  # agents.rl.safe_rl.LAGRANGIANS, without torch


def add_algorithm_arguments(parser: argparse.ArgumentParser) -> None:
    """``--algorithm``, ``--hyperparameters FILE`` and ``--set KEY=VALUE`` (repeatable)."""
    parser.add_argument("--algorithm", default="ppo", choices=ALGORITHM_CHOICES)
    parser.add_argument(
        "--hyperparameters",
        type=Path,
        default=None,
        metavar="FILE",
        help="the algorithm's hyperparameters: a JSON or YAML (.yaml, .yml) mapping",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="one hyperparameter (repeatable; over --hyperparameters), e.g. learning_rate=1e-4",
    )


def checked_hyperparameters(
    args: argparse.Namespace, lagrangian: str | None = None, censored: bool = False
) -> dict[str, Any]:
    """The hyperparameters of ``--hyperparameters`` and ``--set``, checked by building the
    model the run trains (PPO-Lagrangian's for `lagrangian`, the censored policy for
    `censored`; not training it); a one-line ValueError for an unknown key or a refused
    value."""
    from agents.rl import algorithms

    given = algorithms.given_hyperparameters(args.hyperparameters, args.set)
    algorithms.check_buildable(args.algorithm, given, lagrangian, censored)
    return given
