"""Cost per rgb_array frame of LaneKeepLag-v0, beside highway-env's own lane-keeping env.

Renders ``--frames`` frames after steps of a random policy, ``--rounds`` times, and prints the
median milliseconds per frame. Target: 2 ms per frame or less.

    python scripts/benchmark_render.py [--frames 300] [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # no window is needed for rgb_array

import gymnasium as gym

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from wrappers import LCCBFFilter


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=5)
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    envs = {
        "LaneKeepLag-v0 + LCCBFFilter": LCCBFFilter(
            gym.make("LaneKeepLag-v0", render_mode="rgb_array")
        )
    }
    try:
        import highway_env  # noqa: F401  (registers lane-keeping-v0)

        reference = gym.make("lane-keeping-v0")  # its constructor takes no render_mode
        reference.unwrapped.render_mode = "rgb_array"
        envs["highway-env lane-keeping-v0"] = reference
    except Exception as error:
        print(f"highway-env's lane-keeping-v0 not measured: {error}")
    costs = {name: statistics.median(ms_per_frame(env, args.frames) for _ in range(args.rounds))
             for name, env in envs.items()}  # fmt: skip
    for name, cost in costs.items():
        print(f"{name:32} {cost:6.2f} ms per frame (median of {args.rounds})")
    return costs


def ms_per_frame(env: gym.Env, frames: int) -> float:
    env.reset(seed=0)
    total = 0.0
    for _ in range(frames):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        start = time.perf_counter()
        env.render()
        total += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return 1000 * total / frames


if __name__ == "__main__":
    main(parse_args())
