"""Single-env steps per second of LaneKeepLag-v0, bare and filtered, beside CartPole-v1.

Every env is built with ``gymnasium.make`` (so with its default wrappers) and stepped with random
actions drawn from its action space beforehand (seeded), resetting when an episode ends. Each
measurement is repeated ``--rounds`` times, interleaved so that machine noise hits all envs alike,
and the medians are reported.

Targets: bare LaneKeepLag >= 1.0x CartPole, with LCCBFFilter >= 0.5x CartPole.

    python scripts/benchmark.py [--steps 20000] [--rounds 7] [--out results/benchmark.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from wrappers import LCCBFFilter

TARGETS = {"LaneKeepLag-v0": 1.0, "LaneKeepLag-v0 + LCCBFFilter": 0.5}


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per measurement")
    parser.add_argument("--rounds", type=int, default=7, help="measurements per env")
    parser.add_argument("--out", type=Path, default=Path("results/benchmark.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    makers: dict[str, Callable[[], gym.Env]] = {
        "CartPole-v1": lambda: gym.make("CartPole-v1"),
        "LaneKeepLag-v0": lambda: gym.make("LaneKeepLag-v0"),
        "LaneKeepLag-v0 + LCCBFFilter": lambda: LCCBFFilter(gym.make("LaneKeepLag-v0")),
        "LaneKeepLag-v0 + LCCBFFilter(sampled=False)": lambda: LCCBFFilter(
            gym.make("LaneKeepLag-v0"), sampled=False
        ),
    }
    envs = {name: make() for name, make in makers.items()}
    rates: dict[str, list[float]] = {name: [] for name in envs}
    for _ in range(args.rounds):
        for name, env in envs.items():
            rates[name].append(steps_per_second(env, args.steps))
    medians = {name: statistics.median(r) for name, r in rates.items()}
    baseline = medians["CartPole-v1"]
    print(f"{'env':45} {'median steps/s':>15} {'x CartPole':>11} {'target':>7}")
    for name, rate in medians.items():
        target = TARGETS.get(name)
        verdict = (
            ""
            if target is None
            else f">= {target}" + (" ok" if rate >= target * baseline else " MISSED")
        )
        print(f"{name:45} {rate:15,.0f} {rate / baseline:11.2f} {verdict:>7}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    record = {"machine": platform.platform(), "processor": platform.processor(), "medians": medians}
    args.out.write_text(json.dumps(record, indent=2))
    return medians


def steps_per_second(env: gym.Env, steps: int) -> float:
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


if __name__ == "__main__":
    main(parse_args())
