"""PPO trained with and without the safety filters in the loop, on the ``track`` task.

For every seed: PPO trained with no filter and with CBF, LCCBF and BSCBF; PPO trained at xi = 0
(no lag). Then each policy is evaluated with ``agents.evaluation`` (the engine of
``scripts/evaluate.py``) on ``--episodes`` episodes from S_lc ∩ S~: with its training filter; the
unfiltered policy under every filter; the xi = 0 policy on the lagged car (xi = 0.3) with and
without filters. Writes ``<results>/ppo_experiments.json``, the learning curves to
``<figures>/ppo_learning_curves.png`` and prints the tables.

    python scripts/ppo_experiments.py [--seeds 0 1 2] [--timesteps 100000] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import warnings
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

TRAIN_FILTERS = ("none", "cbf", "lccbf", "bscbf")
DEPLOY_FILTERS = ("none", "cbf", "lccbf", "bscbf", "hocbf")


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes per cell")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=Path, default=Path("results/ppo_runs"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--figures", type=Path, default=Path("docs/figures"))
    return parser.parse_args()


def main(args: argparse.Namespace) -> dict[str, Any]:
    jobs = [(f, 0.3, s) for f in TRAIN_FILTERS for s in args.seeds] + [
        ("none", 0.0, s) for s in args.seeds
    ]
    with Pool(args.workers) as pool:
        pool.starmap(train_one, [(args.runs, f, xi, s, args.timesteps) for f, xi, s in jobs])
    report = {"timesteps": args.timesteps, "seeds": args.seeds, "training": {}, "deployment": {}}
    for f in TRAIN_FILTERS:
        runs = [run_dir(args.runs, f, 0.3, s) for s in args.seeds]
        report["training"][f] = {
            "violation_steps": [read(r)["safety"]["violation_steps"] for r in runs],
            "final": [evaluate(r, f, 0.3, args.episodes) for r in runs],
        }
    for f in DEPLOY_FILTERS:
        runs = [run_dir(args.runs, "none", 0.3, s) for s in args.seeds]
        report["deployment"][f"trained none, xi 0.3 -> {f}"] = [
            evaluate(r, f, 0.3, args.episodes) for r in runs
        ]
        runs = [run_dir(args.runs, "none", 0.0, s) for s in args.seeds]
        report["deployment"][f"trained none, xi 0 -> xi 0.3, {f}"] = [
            evaluate(r, f, 0.3, args.episodes) for r in runs
        ]
    report["deployment"]["trained none, xi 0 -> xi 0, none"] = [
        evaluate(run_dir(args.runs, "none", 0.0, s), "none", 0.0, args.episodes) for s in args.seeds
    ]
    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / "ppo_experiments.json").write_text(json.dumps(report, indent=1))
    plot_curves(args, args.figures / "ppo_learning_curves.png")
    print_tables(report)
    return report


def run_dir(root: Path, filt: str, xi: float, seed: int) -> Path:
    return root / f"track_{filt}_xi{xi:g}_s{seed}"


def read(run: Path) -> dict[str, Any]:
    return json.loads((run / "run.json").read_text())


def train_one(root: Path, filt: str, xi: float, seed: int, timesteps: int) -> None:
    from agents.ppo import train

    out = run_dir(root, filt, xi, seed)
    if (out / "run.json").exists() and read(out)["timesteps"] == timesteps:
        return  # already trained with these settings
    train(out, filter=filt, task="track", timesteps=timesteps, seed=seed, xi=xi)


def evaluate(run: Path, filt: str, xi: float, episodes: int) -> dict[str, float]:
    from agents import evaluation, load

    policy = load(run)
    cell = evaluation.Cell(
        controller=str(run / "model.zip"), filter=filt, xi=xi, dt=policy.run["env_kwargs"]["dt"],
        task="track", init_set="lccbf", episodes=episodes, seed=1,
    )  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        row = evaluation.summarize(cell, evaluation.evaluate(cell, policy, "numpy"))
    return {
        k: row[k] for k in ("violations", "violation_rate", "mean_tracking_error", "singular_rate")
    }


def plot_curves(args: argparse.Namespace, out: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 4.5))
    grid = np.linspace(0, args.timesteps, 50)
    for f in TRAIN_FILTERS:
        curves = []
        for seed in args.seeds:
            steps, returns = np.array(read(run_dir(args.runs, f, 0.3, seed))["learning_curve"]).T
            trailing = np.convolve(returns, np.ones(10) / 10, mode="valid")  # mean of the last 10
            curves.append(np.interp(grid, steps[9:], trailing))
        mean, std = np.mean(curves, axis=0), np.std(curves, axis=0)
        ax.plot(grid, mean, label=f"trained with {f}")
        ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return (10-episode mean)")
    ax.set_title(f"PPO on track, mean ± std over seeds {args.seeds}")
    ax.legend()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(f"wrote {out}")


def print_tables(report: dict[str, Any]) -> None:
    def stats(values: list[float]) -> str:
        return f"{np.mean(values):.3f} ± {np.std(values):.3f}"

    print(
        "| trained with | violating steps in training | final violation rate | tracking error (m) |"
    )
    print("| --- | --- | --- | --- |")
    for f, entry in report["training"].items():
        v = entry["violation_steps"]
        rates = [e["violation_rate"] for e in entry["final"]]
        errors = [e["mean_tracking_error"] for e in entry["final"]]
        print(f"| {f} | {np.mean(v):.0f} ± {np.std(v):.0f} | {stats(rates)} | {stats(errors)} |")
    print("\n| deployment | violation rate | tracking error (m) |")
    print("| --- | --- | --- |")
    for name, entries in report["deployment"].items():
        rates = [e["violation_rate"] for e in entries]
        errors = [e["mean_tracking_error"] for e in entries]
        print(f"| {name} | {stats(rates)} | {stats(errors)} |")


if __name__ == "__main__":
    main(parse_args())
