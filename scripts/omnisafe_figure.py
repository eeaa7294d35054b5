"""The OmniSafe benchmark's table and learning curves, drawn from its saved results.

    python scripts/omnisafe_figure.py --results results/omnisafe/benchmark.json \\
        --figure results/omnisafe/benchmark.png

Prints the table (mean ± std over the seeds, ddof = 0, per method) in Markdown and draws two
panels: the training return and the episode cost against steps, each the mean of the last 50
episodes, mean ± std over the seeds. ``--figure`` defaults to ``results/figures/``, never
into docs/.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras

COLUMNS = (
    ("train_steps", "training steps", "{:.0f}"),
    ("train_violation_steps", "violating steps in training", "{:.0f}"),
    ("final_return", "return (last 50 episodes)", "{:.1f}"),
    ("final_episode_cost", "episode cost (last 50)", "{:.2f}"),
    ("none_violation_rate", "violation rate, no filter", "{:.3f}"),
    ("none_mean_tracking_error", "tracking error (m), no filter", "{:.2f}"),
    ("lccbf_violation_rate", "violation rate, with LCCBF", "{:.3f}"),
    ("lccbf_mean_tracking_error", "tracking error (m), with LCCBF", "{:.2f}"),
    ("lccbf_filter_active_fraction", "LCCBF active, deployed", "{:.3f}"),
    ("train_seconds", "training (s)", "{:.0f}"),
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/omnisafe/benchmark.json"))
    parser.add_argument("--figure", type=Path, default=Path("results/figures/omnisafe.png"))
    return parser.parse_args(argv)


def methods(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The runs of each method, in the order the results give them."""
    grouped: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        grouped[row["method"]].append(row)
    return dict(grouped)


def markdown(grouped: dict[str, list[dict[str, Any]]]) -> str:
    """The table: one row per method, each figure mean ± std over its seeds."""
    head = ["method", "seeds", *(title for _, title, _ in COLUMNS)]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for method, runs in grouped.items():
        cells = [method, str(len(runs))]
        for key, _, form in COLUMNS:
            values = np.array([run[key] for run in runs], dtype=float)
            cells.append(f"{form.format(values.mean())} ± {form.format(values.std())}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def draw(grouped: dict[str, list[dict[str, Any]]], figure: Path) -> None:
    """The two panels of learning curves, one line (± std band) per method."""
    plt = extras.pyplot("the OmniSafe benchmark's figure")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for method, runs in grouped.items():
        steps = np.array(runs[0]["curve_steps"], dtype=float)
        for ax, key in zip(axes, ("return_curve", "cost_curve"), strict=True):
            length = min(len(run[key]) for run in runs)
            values = np.array(
                [[np.nan if v is None else v for v in run[key][:length]] for run in runs]
            )
            mean, std = np.nanmean(values, axis=0), np.nanstd(values, axis=0)
            low = np.maximum(mean - std, 0.0) if key == "cost_curve" else mean - std  # cost >= 0
            (line,) = ax.plot(steps[:length], mean, label=method, lw=1.4)
            ax.fill_between(steps[:length], low, mean + std, color=line.get_color(), alpha=0.15)
    axes[0].set(xlabel="training steps", ylabel="episode return (last 50 episodes)")
    axes[1].set(xlabel="training steps", ylabel="episode cost (last 50 episodes)")
    axes[1].set_yscale("symlog", linthresh=1.0)
    axes[1].set_ylim(bottom=0.0)
    axes[0].legend(fontsize=7, loc="lower right")
    figure.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, figure, dpi=90)
    print(f"wrote {figure}")


def main(args: argparse.Namespace) -> None:
    result = json.loads(args.results.read_text())
    grouped = methods(result["rows"])
    print(markdown(grouped))
    draw(grouped, args.figure)


if __name__ == "__main__":
    main(parse_args())
