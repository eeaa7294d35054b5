"""Cost per rgb_array frame of LaneKeepLag-v0, beside highway-env's own lane-keeping env.

Renders ``--frames`` frames after steps of a random policy, ``--rounds`` times interleaved, and
prints the median frames per second of each with their ratio to highway-env's lane-keeping-v0
(milliseconds per frame are 1000 / that), and writes them to ``--out``.

    python scripts/benchmark_render.py [--frames 300] [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
import time
from functools import partial
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # no window is needed for rgb_array

import gymnasium as gym
import highway_env  # noqa: F401  (registers lane-keeping-v0)

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.reporting.benchmarks import interleaved_medians, report_rates
from wrappers import LCCBFFilter

BASELINE = "highway-env lane-keeping-v0"


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_render.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    reference = gym.make("lane-keeping-v0")  # its constructor takes no render_mode
    reference.unwrapped.render_mode = "rgb_array"
    envs = {
        BASELINE: reference,
        "LaneKeepLag-v0 + LCCBFFilter": LCCBFFilter(
            gym.make("LaneKeepLag-v0", render_mode="rgb_array")
        ),
    }
    measurements = {name: partial(frames_per_second, e, args.frames) for name, e in envs.items()}
    results = interleaved_medians(measurements, args.rounds)
    return report_rates(results, BASELINE, "frames/s", args.out, frames=args.frames)


def frames_per_second(env: gym.Env, frames: int) -> float:
    env.reset(seed=0)
    total = 0.0
    for _ in range(frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        start = time.perf_counter()
        env.render()
        total += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return frames / total


if __name__ == "__main__":
    main(parse_args())
