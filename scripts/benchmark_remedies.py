"""Env-steps per second of the remedies of docs/guarantees.md, on the numpy and the fused path.

Each remedy is an evaluation cell (``agents.evaluation.Cell``: adversarial ``bangbang:0.2``
commands from LCCBF's set, dt = 0.01 s, 10 s episodes) with the every-instant filter at
``--instants`` a hold, run on the numpy path and on the fused one (``evaluate(cell,
path=...)``). The baseline is today's one-step LCCBF, fused, measured in the same run. Each
measurement is timed once untimed first (numba compiles, or loads its cache), then
``--rounds`` times, interleaved so that machine noise hits all alike; the medians are printed
with their ratio to the baseline and written to ``--out``.

    python scripts/benchmark_remedies.py [--episodes 2000] [--rounds 5]
        [--out results/benchmark_remedies.json]
"""

from __future__ import annotations

import argparse
import time
import warnings
from functools import partial
from pathlib import Path
from typing import Any

from agents import evaluation
from agents.evaluation import Cell
from agents.experiments.remedies import ISSF_EPSILON
from agents.reporting.benchmarks import interleaved_medians, report_rates

BASELINE = "LCCBF, one step, fused"


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2000, help="episodes a measurement")
    parser.add_argument("--instants", type=int, default=5, help="the filter's instants a hold")
    parser.add_argument("--rounds", type=int, default=5, help="measurements per cell and path")
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_remedies.json"))
    return parser.parse_args()


def remedies(instants: int) -> dict[str, dict[str, Any]]:
    """Each remedy's cell arguments beside the common ones."""
    rate = {"steer_rate_max": 1.0, "filter_steer_rate_max": 1.0}
    gusts = {"disturbance": 0.2, "disturbance_profile": "gusts"}
    return {
        "every instant": {"instants": instants},
        "rate-aware, 1 rad/s": {"instants": instants, **rate},
        "rate-aware + invariant set": {"instants": instants, **rate, "rate_invariant": True},
        "bound given, gusts 0.2 m/s": {"instants": instants, **gusts, "disturbance_bound": 0.2},
        "ISSf, gusts 0.2 m/s": {"instants": instants, **gusts, "issf_epsilon": ISSF_EPSILON},
    }


def main(args: argparse.Namespace) -> dict[str, float]:
    common = {"controller": "bangbang:0.2", "filter": "lccbf", "episodes": args.episodes}
    measurements = {BASELINE: partial(steps_per_second, Cell(**common), "fused")}
    for name, kwargs in remedies(args.instants).items():
        for path in ("numpy", "fused"):
            cell = Cell(**common, **kwargs)
            measurements[f"{name}, {path}"] = partial(steps_per_second, cell, path)
    for measure in measurements.values():
        measure()  # compiled, or loaded from numba's cache, before the timed rounds
    results = interleaved_medians(measurements, args.rounds)
    extra = {"episodes": args.episodes, "instants": args.instants}
    return report_rates(results, BASELINE, "env-steps/s", args.out, **extra)


def steps_per_second(cell: Cell, path: str) -> float:
    """The cell's env-steps (every episode's steps) over the seconds its evaluation took."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # singular states, counted in the rows
        start = time.perf_counter()
        stats = evaluation.evaluate(cell, path=path)
        seconds = time.perf_counter() - start
    return float(stats.steps.sum()) / seconds


if __name__ == "__main__":
    main(parse_args())
