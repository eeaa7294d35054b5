"""Batched speed: the vector env and the fused evaluation path beside CartPoleVectorEnv.

Measures env-steps per second at ``--num-envs`` (default 100k) of
``gymnasium.make_vec("CartPole-v1")``, of ``make_vec("LaneKeepLag-v0")`` bare and under
``wrappers.vector.LCCBFFilter``, and the time of one evaluation cell of ``--num-envs`` episodes
of 10 s at dt = 0.01 (LinearController, LCCBF) on the fused path, compiled beforehand. Each
measurement is repeated ``--rounds`` times, interleaved, and the medians are reported.

Targets: vector env + LCCBFFilter >= 1x CartPoleVectorEnv; fused path >= 10x.

    python scripts/benchmark_vector.py [--num-envs 100000] [--steps 30] [--rounds 5]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
import wrappers.vector
from agents import evaluation, fused


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=100_000)
    parser.add_argument("--steps", type=int, default=30, help="vector steps per measurement")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_vector.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    n = args.num_envs
    rng = np.random.default_rng(0)
    envs = {
        "CartPoleVectorEnv": (
            gym.make_vec("CartPole-v1", num_envs=n),
            rng.integers(0, 2, (args.steps, n)),
        ),
        "LaneKeepLag vector": (gym.make_vec("LaneKeepLag-v0", num_envs=n), None),
        "LaneKeepLag vector + LCCBFFilter": (
            wrappers.vector.LCCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=n)),
            None,
        ),
    }
    lane_actions = rng.uniform(-1, 1, (args.steps, n, 1))
    cell = evaluation.Cell(controller="linear", filter="lccbf", episodes=n, init_set="lccbf")
    states = evaluation.initial_states(cell)
    fused.run(
        evaluation.Cell(controller="linear", filter="lccbf", episodes=8), states[:8]
    )  # compile
    rates: dict[str, list[float]] = {name: [] for name in [*envs, "fused evaluation (LCCBF)"]}
    cell_seconds = []
    for _ in range(args.rounds):
        for name, (env, actions) in envs.items():
            rates[name].append(vector_rate(env, lane_actions if actions is None else actions))
        start = time.perf_counter()
        records = fused.run(cell, states)
        cell_seconds.append(time.perf_counter() - start)
        rates["fused evaluation (LCCBF)"].append(records.steps.sum() / cell_seconds[-1])
    medians = {name: statistics.median(r) for name, r in rates.items()}
    baseline = medians["CartPoleVectorEnv"]
    print(f"N = {n:,}: env-steps per second, medians of {args.rounds} rounds")
    for name, rate in medians.items():
        print(f"  {name:36} {rate / 1e6:8.1f} M   {rate / baseline:6.2f} x CartPoleVectorEnv")
    cell_time = statistics.median(cell_seconds)
    print(f"one cell, {n:,} episodes of 10 s at dt = 0.01 (fused): {cell_time:.2f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "machine": platform.platform(),
        "num_envs": n,
        "medians": medians,
        "cell_seconds": cell_time,
    }
    args.out.write_text(json.dumps(record, indent=2))
    return medians


def vector_rate(env: gym.vector.VectorEnv, actions: np.ndarray) -> float:
    env.reset(seed=0)
    start = time.perf_counter()
    for action in actions:
        env.step(action)
    return actions.shape[0] * env.num_envs / (time.perf_counter() - start)


if __name__ == "__main__":
    main(parse_args())
