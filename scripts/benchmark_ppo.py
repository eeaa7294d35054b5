"""PPO training throughput on LaneKeepLag (track, LCCBF in the loop) beside CartPole-v1.

Both train stable-baselines3 PPO with the project's settings (``agents.ppo.PPO_SETTINGS``), one env,
one torch thread, for ``--steps`` steps after a warm-up, ``--rounds`` times interleaved; prints
median steps per second. Target: LaneKeepLag with LCCBF >= 0.9x CartPole-v1.

    python scripts/benchmark_ppo.py [--steps 8192] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.ppo import PPO_SETTINGS, make_env


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8192)
    parser.add_argument("--rounds", type=int, default=3)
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
    rates: dict[str, list[float]] = {name: [] for name in models}
    for _ in range(args.rounds):
        for name, model in models.items():
            start = time.perf_counter()
            model.learn(args.steps, reset_num_timesteps=False)
            rates[name].append(args.steps / (time.perf_counter() - start))
    medians = {name: statistics.median(r) for name, r in rates.items()}
    baseline = medians["CartPole-v1"]
    for name, rate in medians.items():
        print(f"{name:34} {rate:8.0f} steps/s   {rate / baseline:5.2f} x CartPole-v1")
    return medians


if __name__ == "__main__":
    main(parse_args())
