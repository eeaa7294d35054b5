"""PPO trained with and without the safety filters in the loop, on the ``track`` task."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic, write_text_atomic
from lanekeep_env.core import extras
from lanekeep_env.model.design import FILTER_CHOICES

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra
LAG = 0.3  # s: the car's lag, Table I
TRAIN_FILTERS = tuple(f for f in FILTER_CHOICES if f != "hocbf")  # HOCBF goes singular
DEPLOY_FILTERS = FILTER_CHOICES
GRID_POINTS = 50  # the common grid of the saved curves: small enough to track in docs/results
TRAILING = 10  # episodes in the trailing mean of the return curve
ROOT = Path(__file__).resolve().parents[2]  # the clone: its tracked docs and models
PROTECTED = (
    "docs",
    "agents/policies",
)  # tracked outputs: never overwritten without --regenerate-docs
DOCS_REPORT = Path("docs/results/ppo_experiments.json")
DOCS_FIGURE = Path("docs/figures/ppo_learning_curves.png")
FIGURE_NAME = "ppo_learning_curves.png"
STYLES: dict[str, dict[str, Any]] = {"lccbf": {"lw": 3}, "bscbf": {"ls": "--"}}


def is_protected(path: Path) -> bool:
    """Whether ``path`` lies in a tracked output folder of the repository (``docs/``, the
    pretrained policies in ``agents/policies/``)."""
    resolved = (Path.cwd() / path).resolve()
    return any(resolved.is_relative_to(ROOT / folder) for folder in PROTECTED)


def run_experiments(args: argparse.Namespace) -> dict[str, Any]:
    """Train every run (skipping finished ones) and evaluate them, through ``agents.sweep``,
    and gather the report."""
    from agents.experiments import sweep

    lagged = [
        sweep.Trial("track", f, s, LAG, timesteps=args.timesteps)
        for f in TRAIN_FILTERS
        for s in args.seeds
    ]
    lag_free = [sweep.Trial("track", "none", s, 0.0, timesteps=args.timesteps) for s in args.seeds]
    sweep.train_trials(lagged + lag_free, args.runs, args.workers, args.address)
    own = {f: [sweep.Deployment(t, f, LAG) for t in lagged if t.filter == f] for f in TRAIN_FILTERS}
    unfiltered = {
        f: [sweep.Deployment(t, f, LAG) for t in lagged if t.filter == "none"]
        for f in DEPLOY_FILTERS
    }
    transferred = {f: [sweep.Deployment(t, f, LAG) for t in lag_free] for f in DEPLOY_FILTERS}
    at_zero = [sweep.Deployment(t, "none", 0.0) for t in lag_free]
    groups = [*own.values(), *unfiltered.values(), *transferred.values(), at_zero]
    cells = list(dict.fromkeys(d for group in groups for d in group))
    sweep.evaluate_trials(cells, args.runs, args.episodes, args.workers, args.address)

    def figures(group: list[Any]) -> list[dict[str, Any]]:
        return [sweep.read_evaluations(args.runs / "trials" / d.trial.name)[d.key] for d in group]

    runs = {
        f: [sweep.read_run(args.runs / "trials" / d.trial.name) for d in own[f]]
        for f in TRAIN_FILTERS
    }
    deployment = {f"trained none, xi 0.3 -> {f}": figures(g) for f, g in unfiltered.items()}
    deployment |= {f"trained none, xi 0 -> xi 0.3, {f}": figures(g) for f, g in transferred.items()}
    deployment["trained none, xi 0 -> xi 0, none"] = figures(at_zero)
    training = {
        f: {
            "violation_steps": [r["safety"]["violation_steps"] for r in runs[f]],
            "final": figures(own[f]),
        }
        for f in TRAIN_FILTERS
    }
    return {
        "timesteps": args.timesteps,
        "seeds": args.seeds,
        "episodes": args.episodes,
        "training": training,
        "deployment": deployment,
        "curves": curves(list(runs.values()), TRAIN_FILTERS, args.timesteps),
    }


def write_json(report: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(report, indent=1))
    print(f"wrote {path}")


def return_curve(run: dict[str, Any], grid: np.ndarray) -> np.ndarray:
    """The trailing mean of the last TRAILING episode returns (fewer in a run that short), at
    each step of ``grid``."""
    steps, returns = np.array(run["learning_curve"], dtype=float).reshape(-1, 2).T
    window = max(1, min(TRAILING, len(returns)))
    trailing = np.convolve(returns, np.ones(window) / window, mode="valid")
    return np.interp(grid, steps[window - 1 :], trailing)


def cost_curve(run: dict[str, Any], grid: np.ndarray) -> np.ndarray:
    """Violating steps in the rollout that holds each step of ``grid`` (from the cumulative
    counts the training callback logs at the end of each rollout)."""
    ends, cumulative = np.array(run["violations_curve"], dtype=float).T
    per_rollout = np.diff(cumulative, prepend=0.0)
    index = np.minimum(np.searchsorted(ends, grid), len(ends) - 1)  # first rollout ending >= t
    return per_rollout[index]


def curves(runs: list[list[dict[str, Any]]], names: tuple[str, ...], timesteps: int) -> dict:
    """Mean and std over seeds of both curves, per training filter, on a common grid; the grid
    starts where the first trailing mean exists (TRAILING episodes of 200 steps at 100k)."""
    grid = np.linspace(timesteps / GRID_POINTS, timesteps, GRID_POINTS)
    out: dict[str, Any] = {
        "grid": grid.round(1).tolist(),
        "return": {},
        "cost": {},
        "rollout_steps": runs[0][0]["ppo"]["n_steps"] * runs[0][0]["n_envs"],
    }
    for name, seeds in zip(names, runs, strict=True):
        for key, curve in (("return", return_curve), ("cost", cost_curve)):
            values = np.array([curve(run, grid) for run in seeds])
            out[key][name] = {
                "mean": values.mean(0).round(3).tolist(),
                "std": values.std(0).round(3).tolist(),
            }
    return out


def plot_curves(report: dict[str, Any], out: Path) -> dict[str, Any]:
    """Return and cost, mean ± std over seeds, side by side; returns the title, the panels'
    labels and the curves drawn."""
    data = report["curves"]
    grid = np.array(data["grid"])
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    labels = {
        "return": f"episode return ({TRAILING}-episode trailing mean)",
        "cost": f"violating steps per rollout ({data['rollout_steps']} steps)",
    }
    for ax, key in zip(axes, ("return", "cost"), strict=True):
        for name, curve in data[key].items():
            mean, std = np.array(curve["mean"]), np.array(curve["std"])
            ax.plot(grid, mean, label=f"trained with {name}", **STYLES.get(name, {}))
            ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
        ax.set_xlabel("environment steps")
        ax.set_ylabel(labels[key])
        ax.legend()
    axes[1].set_ylim(bottom=-0.02 * data["rollout_steps"])  # zero curves sit visibly on the axis
    seeds = ", ".join(str(s) for s in report["seeds"])
    title = f"PPO on track (xi = 0.3 s): mean ± std over seeds {seeds}"
    fig.suptitle(title)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    save_figure_atomic(fig, out, dpi=90)
    plt.close(fig)
    print(f"wrote {out}")
    return {"title": title, "panels": [ax.get_ylabel() for ax in axes], **data}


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
