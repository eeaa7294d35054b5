"""PPO training throughput on LaneKeepLag (track, LCCBF in the loop) beside CartPole-v1.

Both train stable-baselines3 PPO with the project's settings (``agents.rl.ppo.PPO_SETTINGS``), one
env, one torch thread, for ``--steps`` steps after a warm-up, ``--rounds`` times interleaved; prints
the median steps per second with their ratio to CartPole-v1 and writes them to ``--out``.

    python scripts/benchmark_ppo.py [--steps 8192] [--rounds 3]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.reporting.benchmarks import interleaved_medians, report_rates
from agents.rl.ppo import PPO_SETTINGS, make_env


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8192)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_ppo.json"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, float]:
    torch.set_num_threads(1)
    makers = {
        "CartPole-v1": lambda: Monitor(gym.make("CartPole-v1")),
        "LaneKeepLag track + LCCBFFilter": lambda: make_env("lccbf", "track"),
    }
    models = {
        name: PPO("MlpPolicy", DummyVecEnv([make]), seed=0, **PPO_SETTINGS)
        for name, make in makers.items()
    }
    for model in models.values():
        model.learn(PPO_SETTINGS["n_steps"])  # warm-up
    measurements = {name: partial(learn_rate, model, args.steps) for name, model in models.items()}
    results = interleaved_medians(measurements, args.rounds)
    return report_rates(results, "CartPole-v1", "steps/s", args.out, steps=args.steps)


def learn_rate(model: PPO, steps: int) -> float:
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


if __name__ == "__main__":
    main(parse_args())
