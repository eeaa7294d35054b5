"""The sweep's timing: what Ray Tune adds to each trial over training it here, and a grid run
sequentially against the same grid on Ray; ``scripts/benchmark_sweep.py`` is its command and
its help."""

from __future__ import annotations

import argparse
import shutil
import statistics
import time
from pathlib import Path
from typing import Any

from agents.experiments import distributed, sweep
from agents.reporting.benchmarks import write_record
from agents.reporting.tables import print_table
from lanekeep_env.model.design import FILTER_CHOICES

DEPLOY = ["none", "lccbf"]  # each grid policy is evaluated with and without LCCBF


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description="How much Ray Tune adds to each trial of a sweep.")
    parser.add_argument("--filters", nargs="+", default=[f for f in FILTER_CHOICES if f != "hocbf"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--grid", action="store_true", help="also time a grid both ways")
    parser.add_argument("--tiny", type=int, default=8, help="trials in the overhead measurement")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("results/benchmark_sweep"))
    args = parser.parse_args(argv)
    if min(args.tiny, args.rounds, args.workers, args.timesteps, args.episodes) < 1:
        parser.error("--tiny, --rounds, --workers, --timesteps and --episodes must be >= 1")
    return args


def fresh(folder: Path) -> Path:
    shutil.rmtree(folder, ignore_errors=True)
    return folder.resolve()


def sequential(trials: list[sweep.Trial], root: Path, episodes: int) -> float:
    """Seconds to train, then evaluate with and without LCCBF, each trial in turn, here."""
    started = time.perf_counter()
    for trial in trials:
        sweep.train_trial(trial, root)
        for deployment in sweep.deployments(trial, DEPLOY, [sweep.OWN]):
            distributed.evaluate_cell(deployment.cell(root, episodes), "numpy")
    return time.perf_counter() - started


def on_ray(trials: list[sweep.Trial], root: Path, episodes: int, workers: int) -> float:
    """Seconds for ``agents.sweep`` to train and evaluate the same trials on Ray."""
    started = time.perf_counter()
    sweep.train_trials(trials, root, workers, None)
    cells = [d for t in trials for d in sweep.deployments(t, DEPLOY, [sweep.OWN])]
    sweep.evaluate_trials(cells, root, episodes, workers, None)
    return time.perf_counter() - started


def overhead(args: argparse.Namespace, round_: int) -> dict[str, float]:
    """One round of the tiny trials, here and on Tune (one at a time)."""
    trials = [sweep.Trial(filter="lccbf", seed=s, timesteps=64) for s in range(args.tiny)]
    here_root, tune_root = (fresh(args.out / f"tiny_{w}_{round_}") for w in ("here", "tune"))
    started = time.perf_counter()
    for trial in trials:
        sweep.train_trial(trial, here_root)
    here = time.perf_counter() - started
    started = time.perf_counter()
    sweep.train_trials(trials, tune_root, 1, None)
    tune = time.perf_counter() - started
    return {"here": here, "tune": tune, "per_trial": (tune - here) / args.tiny}


def main(args: argparse.Namespace) -> dict[str, Any]:
    begun = time.perf_counter()
    distributed.start(None, args.workers)
    ray_start = time.perf_counter() - begun
    rounds = [overhead(args, k) for k in range(args.rounds)]
    per_trial = statistics.median(r["per_trial"] for r in rounds)
    rows = [
        {"what": "Ray start", "seconds": ray_start},
        {"what": f"Tune's overhead per trial (median of {args.rounds})", "seconds": per_trial},
    ]
    grid = time_grid(args) if args.grid else None
    if grid is not None:
        rows += [
            {
                "what": f"grid of {grid['trials']} trials, one after another",
                "seconds": grid["sequential"],
            },
            {
                "what": f"grid of {grid['trials']} trials, agents.sweep on {args.workers} CPUs",
                "seconds": grid["ray"],
            },
        ]
    print_table(rows, [("", lambda r: r["what"]), ("seconds", lambda r: f"{r['seconds']:.1f}")])
    return write_record(
        args.out / "benchmark_sweep.json",
        begun,
        ray_start=ray_start,
        overhead_rounds=rounds,
        per_trial_overhead=per_trial,
        grid=grid,
    )


def time_grid(args: argparse.Namespace) -> dict[str, Any]:
    """The grid trained and evaluated here, one trial after another, then by the sweep."""
    trials = [
        sweep.Trial(filter=f, seed=s, timesteps=args.timesteps)
        for f in args.filters
        for s in args.seeds
    ]
    alone = sequential(trials, fresh(args.out / "grid_here"), args.episodes)
    ray = on_ray(trials, fresh(args.out / "grid_ray"), args.episodes, args.workers)
    return {
        "trials": len(trials),
        "timesteps": args.timesteps,
        "episodes": args.episodes,
        "sequential": alone,
        "ray": ray,
        "speedup": alone / ray,
    }
