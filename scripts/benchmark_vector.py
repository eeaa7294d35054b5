"""Batched speed: the vector env and the fused evaluation path beside CartPoleVectorEnv.

Measures env-steps per second at ``--num-envs`` (default 100k) of
``gymnasium.make_vec("CartPole-v1")``, of ``make_vec("LaneKeepLag-v0")`` bare and under
``wrappers.vector.LCCBFFilter``, and of one evaluation cell of ``--num-envs`` episodes of 10 s
at dt = 0.01 (LinearController (4), by default under the sampled LCCBF from S_lc ∩ S~; see
``--fused-filter`` and ``--fused-init-set``) on the fused path, compiled
beforehand; the cell's rate counts the env-steps its episodes ran. Each measurement is repeated
``--rounds`` times, interleaved, and the medians are printed with their ratio to
CartPoleVectorEnv. The fused path's threads follow ``lanekeep_env.compiled.kernel_threads``
(``LANEKEEP_NUM_THREADS`` fixes them). ``--road`` puts every env and the cell on a road
(``lanekeep_env.road``); on a curved one the cell's controller adds its curvature feedforward,
and the vector envs are measured after `CURVED_WARMUP` steps by default: from the reset every
car is still on the road's straight lead-in, where no corner reaches a clothoid.

    python scripts/benchmark_vector.py [--num-envs 100000] [--steps 30] [--rounds 5]
    python scripts/benchmark_vector.py --road curve --num-envs 10000  # after 300 steps
    python scripts/benchmark_vector.py --plant --num-envs 10000
    python scripts/benchmark_vector.py --num-envs 10000 --warmup 300  # with steady autoresets
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
import wrappers.vector
from agents import evaluation
from agents.controllers.linear import LinearController
from agents.evaluation import fused
from agents.evaluation.fused_plant import Sensed
from agents.reporting.benchmarks import interleaved_medians, report_rates
from lanekeep_env import compiled
from lanekeep_env.model import lane
from lanekeep_env.road.named import ROAD_NAMES


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-envs", type=int, default=100_000)
    parser.add_argument("--steps", type=int, default=30, help="vector steps per measurement")
    parser.add_argument(
        "--warmup",
        type=int,
        default=None,
        help="vector steps before each measurement: from a few hundred, the cars that leave "
        "the lane restart at a steady rate, and the measurement includes their resets "
        f"(default 0 on the straight road, {CURVED_WARMUP} on a curved one)",
    )
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument(
        "--fused-filter",
        default="lccbf",
        choices=evaluation.FILTER_NAMES,
        help="the fused cell's filter (none: the path without one)",
    )
    parser.add_argument(
        "--fused-init-set",
        default="lccbf",
        choices=lane.INIT_SETS,
        help="the fused cell's initial states (box keeps unfiltered episodes in the lane longer)",
    )
    parser.add_argument("--road", default="straight", choices=ROAD_NAMES)
    parser.add_argument(
        "--plant",
        action="store_true",
        help="add the plant options' rows (vector env and fused cell): the dynamic model (and "
        "the filter designed on its tyres), a "
        "rate limit, gusts, observation noise; and the fused cell on the curve",
    )
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_vector.json"))
    args = parser.parse_args()
    if args.warmup is None:
        args.warmup = 0 if args.road == "straight" else CURVED_WARMUP
    return args


CURVED_WARMUP = 300
"""Vector steps before a measurement on a curved road, by default: after 300 random steps the
cars that stay in the lane are spread over the first 30 m of the named curve, a quarter of
them on a clothoid."""


def main(args: argparse.Namespace) -> dict[str, float]:
    n, rng = args.num_envs, np.random.default_rng(0)
    lane_actions = rng.uniform(-1, 1, (args.warmup + args.steps, n, 1))
    cart_actions = rng.integers(0, 2, (args.warmup + args.steps, n))
    road = {} if args.road == "straight" else {"road": args.road}
    envs = {
        "CartPoleVectorEnv": (gym.make_vec("CartPole-v1", num_envs=n), cart_actions),
        "LaneKeepLag vector": (gym.make_vec("LaneKeepLag-v0", num_envs=n, **road), lane_actions),
        "LaneKeepLag vector + LCCBFFilter": (
            wrappers.vector.LCCBFFilter(gym.make_vec("LaneKeepLag-v0", num_envs=n, **road)),
            lane_actions,
        ),
    }
    if args.plant:
        for label, kwargs in PLANTS.items():
            vec = gym.make_vec("LaneKeepLag-v0", num_envs=n, **road, **kwargs)
            envs[f"LaneKeepLag vector, {label}"] = (vec, lane_actions)
            envs[f"LaneKeepLag vector, {label} + LCCBFFilter"] = (
                wrappers.vector.LCCBFFilter(
                    gym.make_vec("LaneKeepLag-v0", num_envs=n, **road, **kwargs)
                ),
                lane_actions,
            )
        tyre_filter = wrappers.vector.LCCBFFilter(  # designed on the tyre model, compiled
            gym.make_vec("LaneKeepLag-v0", num_envs=n, **road, model="dynamic"), model="dynamic"
        )
        envs[f"LaneKeepLag vector, model=dynamic + {TYRE_FILTER}"] = (tyre_filter, lane_actions)
    measurements: dict[str, Callable[[], float]] = {
        name: partial(vector_rate, env, acts, args.warmup) for name, (env, acts) in envs.items()
    }
    name = f"fused evaluation, linear + {args.fused_filter}"
    cell = {"filter": args.fused_filter, "init_set": args.fused_init_set, "road": args.road}
    measurements[name] = fused_cell(n, cell)
    for label, kwargs in PLANTS.items() if args.plant else ():
        measurements[f"{name}, {label}"] = fused_cell(n, {**cell, **kwargs})
    if args.plant and args.road == "straight":  # a curved road beside the straight one
        measurements[f"{name}, road=curve"] = fused_cell(n, {**cell, "road": "curve"})
        tyres = {**cell, "model": "dynamic", "filter_model": "dynamic"}
        measurements[f"{name}, model=dynamic, {TYRE_FILTER}"] = fused_cell(n, tyres)
    results = interleaved_medians(measurements, args.rounds)
    threads = compiled.kernel_threads(n) if compiled.numba else 0
    return report_rates(
        results,
        "CartPoleVectorEnv",
        "env-steps/s",
        args.out,
        num_envs=n,
        fused_threads=threads,
        road=args.road,
        warmup=args.warmup,
    )


PLANTS: dict[str, dict[str, Any]] = {
    "model=dynamic": {"model": "dynamic"},
    "steer_rate_max=0.5": {"steer_rate_max": 0.5},
    "disturbance=0.2": {"disturbance": 0.2},
    "obs_noise=0.05": {"obs_noise": (0.05, 0.005, 0.005)},
}
"""The plant options' rows of ``--plant`` (the robustness map's settings)."""
TYRE_FILTER = "LCCBFFilter(model='dynamic')"
"""The ``--plant`` rows of the filter designed on the tyre model, on the dynamic car."""


def vector_rate(env: gym.vector.VectorEnv, actions: np.ndarray, warmup: int) -> float:
    """Env-steps/s of the steps after the first ``warmup`` of ``actions``."""
    env.reset(seed=0)
    env.step(actions[0])  # compiles the filter's kernel on the first call
    for action in actions[:warmup]:
        env.step(action)
    start = time.perf_counter()
    for action in actions[warmup:]:
        env.step(action)
    return (actions.shape[0] - warmup) * env.num_envs / (time.perf_counter() - start)


def fused_cell(n: int, settings: dict[str, Any]) -> Callable[[], float]:
    """A measurement of one fused cell of ``n`` episodes of LinearController (4) with the
    `agents.evaluation.Cell` arguments ``settings``, compiled and its states, roads and (for
    plant options) draws made first."""
    cell = evaluation.Cell(controller="linear", episodes=n, **settings)
    car, design, states = cell.car(), cell.design(), evaluation.initial_states(cell)
    policy = LinearController()
    roads = (evaluation.episode_roads(cell), car.course.narrowed) if car.course.curved else None
    p, plant = car.params, Sensed(car.plant, cell.seed, cell.true_state)

    def run(states: np.ndarray) -> float:
        return float(
            fused.run(
                policy, design, p, car.dt, car.u_max, states, car.max_steps, roads, plant
            ).steps.sum()
        )

    def measure() -> float:
        start = time.perf_counter()
        steps = run(states)
        return steps / (time.perf_counter() - start)

    run(states[:8])  # compile
    return measure


if __name__ == "__main__":
    main(parse_args())
