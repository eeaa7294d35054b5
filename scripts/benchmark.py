"""Single-env steps per second of LaneKeepLag-v0, bare and filtered, beside CartPole-v1.

Every env is built with ``gymnasium.make`` (so with its default wrappers) and stepped with random
actions drawn from its action space beforehand (seeded), resetting when an episode ends. Each
measurement is repeated ``--rounds`` times, interleaved so that machine noise hits all envs alike;
the medians are printed with their ratio to CartPole-v1 and written to ``--out``.

    python scripts/benchmark.py [--steps 20000] [--rounds 7] [--out results/benchmark.json]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import gymnasium as gym

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.reporting.benchmarks import interleaved_medians, report_rates
from wrappers import LCCBFFilter


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per measurement")
    parser.add_argument("--rounds", type=int, default=7, help="measurements per env")
    parser.add_argument("--out", type=Path, default=Path("results/benchmark.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    envs = {
        "CartPole-v1": gym.make("CartPole-v1"),
        "LaneKeepLag-v0": gym.make("LaneKeepLag-v0"),
        "LaneKeepLag-v0 + LCCBFFilter": LCCBFFilter(gym.make("LaneKeepLag-v0")),
        "LaneKeepLag-v0 + LCCBFFilter(sampled=False)": LCCBFFilter(
            gym.make("LaneKeepLag-v0"), sampled=False
        ),
        "LaneKeepLag-v0, road=curve": gym.make("LaneKeepLag-v0", road="curve"),
        "LaneKeepLag-v0, road=curve + LCCBFFilter": LCCBFFilter(
            gym.make("LaneKeepLag-v0", road="curve")
        ),
        "LaneKeepLagRoad-v0": gym.make("LaneKeepLagRoad-v0"),
        "LaneKeepLag-v0, model=dynamic": gym.make("LaneKeepLag-v0", model="dynamic"),
        "LaneKeepLag-v0, model=dynamic + LCCBFFilter": LCCBFFilter(
            gym.make("LaneKeepLag-v0", model="dynamic")
        ),
        "LaneKeepLag-v0, model=dynamic + LCCBFFilter(model='dynamic')": LCCBFFilter(
            gym.make("LaneKeepLag-v0", model="dynamic"), model="dynamic"
        ),
        "LaneKeepLag-v0, steer_rate_max=0.5": gym.make("LaneKeepLag-v0", steer_rate_max=0.5),
    }
    measurements = {name: partial(steps_per_second, env, args.steps) for name, env in envs.items()}
    results = interleaved_medians(measurements, args.rounds)
    return report_rates(results, "CartPole-v1", "steps/s", args.out, steps=args.steps)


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
