"""Resets per second of LaneKeepLagRoad-v0 as the episode grows longer, beside CartPole-v1.

A random road is drawn at every reset, as far as the episode can reach (10 m/s for
``time_limit`` s), so a long episode costs its reset a long road. Each measurement is repeated
``--rounds`` times, interleaved; the medians are printed with their ratio to CartPole-v1 and
written to ``--out``.

    python scripts/benchmark_reset.py [--resets 20] [--rounds 5] [--out results/reset.json]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import gymnasium as gym

import lanekeep_env  # noqa: F401  (registers LaneKeepLagRoad-v0)
from agents.reporting.benchmarks import interleaved_medians, report_rates

TIME_LIMITS = (10.0, 1e3, 9e4)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resets", type=int, default=20, help="resets per measurement")
    parser.add_argument("--rounds", type=int, default=5, help="measurements per env")
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_reset.json"))
    return parser.parse_args(argv)


def main(args: argparse.Namespace) -> dict[str, float]:
    envs = {"CartPole-v1": gym.make("CartPole-v1")}
    for limit in TIME_LIMITS:
        envs[f"LaneKeepLagRoad-v0, time_limit={limit:g}"] = gym.make(
            "LaneKeepLagRoad-v0", time_limit=limit
        )
    for env in envs.values():
        env.reset(seed=0)  # numba compiles the road's corner test on the first
    measurements = {
        name: partial(resets_per_second, env, args.resets) for name, env in envs.items()
    }
    results = interleaved_medians(measurements, args.rounds)
    return report_rates(results, "CartPole-v1", "resets/s", args.out, resets=args.resets)


def resets_per_second(env: gym.Env, resets: int) -> float:
    start = time.perf_counter()
    for seed in range(resets):
        env.reset(seed=seed)
    return resets / (time.perf_counter() - start)


if __name__ == "__main__":
    main(parse_args())
