"""The safe-RL comparison from a sweep's table: a Markdown table and a figure, over seeds."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra
DOCS_RESULTS = Path("docs/results/safe_rl.json")
DOCS_FIGURE = Path("docs/figures/safe_rl.png")
FIGURE = Path("results/figures/safe_rl.png")
"""Where the figure goes unless told: never into docs/ by default."""
LAG = 0.3  # s: Table I's, the comparison's on docs/safe_rl.md


def lagrangian_name(row: dict[str, Any]) -> str:
    """``PPO-Lagrangian`` (OmniSafe's PPOLag) or ``PPO-Lagrangian (shaped)``; a row written
    before there were two variants is the shaped one's."""
    return "PPO-Lagrangian" + (" (shaped)" if row.get("lagrangian") != "ppo-lag" else "")


def label(row: dict[str, Any]) -> str:
    """What a variant is, in words: the task and the lag where they are not docs/safe_rl.md's."""
    if row["filter"] == "none":
        words = ["PPO" if row["cost_limit"] is None else lagrangian_name(row)]
    else:
        words = [f"{row['filter'].upper()}-PPO"]
        words += [f"c = {row['intervention_penalty']:g}"] if row["intervention_penalty"] else []
    words += [f"d = {row['cost_limit']:g}"] if row["cost_limit"] is not None else []
    words += ["corrected actions"] if row["corrected_actions"] else []
    words += ["censored corrected actions"] if row.get("censored_actions") else []
    words += [f"xi = {row['xi']:g}"] if row["xi"] != LAG else []
    words += [row["task"]] if row["task"] != "track" else []
    return ", ".join(words)


def variants(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The trials of each variant (everything but the seed, the training budget included),
    labelled in words, in the table's order: no filter first, then by filter, penalty and the
    rest. A ValueError if the trials of a variant were evaluated on different episode counts."""
    if (
        not isinstance(rows, list)
        or not rows
        or not all(isinstance(r, dict) and "variant" in r for r in rows)
    ):
        raise ValueError("not a sweep's results.json (agents.sweep), or one with no trials")
    groups: dict[tuple[str, int], list[dict[str, Any]]] = defaultdict(list)
    order = sorted(
        rows,
        key=lambda r: (
            r["task"],
            r["xi"],
            r["filter"] != "none",
            r["filter"],
            r["cost_limit"] or 0,
            r["intervention_penalty"],
            r["corrected_actions"] or r.get("censored_actions", False),  # relabelled, censored
            r.get("censored_actions", False),
            r.get("lagrangian") == "shaped",
        ),
    )
    for row in order:
        groups[row["variant"], row["timesteps"]].append(row)
    budgets = len({steps for _, steps in groups})
    named = {}
    for (_, steps), trials in groups.items():
        episodes = {
            k: {t.get(k) for t in trials}
            for k in trials[0]
            if k.endswith("_episodes") and not k.startswith("train_")
        }
        if any(len(counts) > 1 for counts in episodes.values()):
            raise ValueError(
                f"{trials[0]['variant']}: its seeds were evaluated on different "
                f"episode counts ({episodes}); evaluate them alike"
            )
        name = label(trials[0]) + (f", {steps:,} steps" if budgets > 1 else "")
        named[name] = trials
    return named


def stat(trials: list[dict[str, Any]], column: str) -> tuple[float, float]:
    """Mean and standard deviation over the seeds (NaN where no trial has the column)."""
    values = np.array([t.get(column, np.nan) for t in trials], dtype=float)
    if np.isnan(values).all():
        return np.nan, np.nan
    return float(np.nanmean(values)), float(np.nanstd(values))


COLUMNS = [  # (title, column with {f} for the deployment filter, format)
    ("violating steps in training", "train_violation_steps", "{:.0f} ± {:.0f}"),
    ("filter active in training", "train_filter_active_rate", "{:.3f} ± {:.3f}"),
    ("return (last 10 episodes)", "final_return", "{:.1f} ± {:.1f}"),
    ("violation rate, with {F}", "{f}_violation_rate", "{:.3f} ± {:.3f}"),
    ("tracking error (m), with {F}", "{f}_mean_tracking_error", "{:.3f} ± {:.3f}"),
    ("{F} active, deployed", "{f}_filter_active_fraction", "{:.3f} ± {:.3f}"),
    ("violation rate, no filter", "none_violation_rate", "{:.3f} ± {:.3f}"),
    ("tracking error (m), no filter", "none_mean_tracking_error", "{:.2f} ± {:.2f}"),
]


def markdown(groups: dict[str, list[dict[str, Any]]], filt: str) -> str:
    titles = [t.format(F=filt.upper()) for t, _, _ in COLUMNS]
    lines = [
        "| trained as | seeds | " + " | ".join(titles) + " |",
        "| --- | --- |" + " --- |" * len(COLUMNS),
    ]
    for name, trials in groups.items():
        cells = []
        for _, column, fmt in COLUMNS:
            mean, std = stat(trials, column.format(f=filt))
            cells.append("" if np.isnan(mean) else fmt.format(mean, std))
        lines.append(f"| {name} | {len(trials)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


PANELS = [  # (title, [(legend, column)], log scale)
    ("violating steps during training", [("", "train_violation_steps")], True),
    (
        "violation rate, deployed",
        [("no filter", "none_violation_rate"), ("with {F}", "{f}_violation_rate")],
        False,
    ),
    ("tracking error with {F} (m)", [("", "{f}_mean_tracking_error")], False),
    (
        "{F} active (share of steps)",
        [("in training", "train_filter_active_rate"), ("deployed", "{f}_filter_active_fraction")],
        False,
    ),
]


def draw(groups: dict[str, list[dict[str, Any]]], filt: str, out: Path) -> list[str]:
    """The four panels, one bar per variant and series (± std over seeds); the panels' titles."""
    names = list(groups)
    fig, axes = plt.subplots(
        1, len(PANELS), figsize=(4.2 * len(PANELS), 0.45 * len(names) + 2), sharey=True
    )
    rows = np.arange(len(names))
    for ax, (title, series, log) in zip(axes, PANELS, strict=True):
        height = 0.8 / len(series)
        for k, (legend, column) in enumerate(series):
            stats = np.array([stat(groups[n], column.format(f=filt)) for n in names])
            bars = ax.barh(
                rows + (k - (len(series) - 1) / 2) * height,
                stats[:, 0],
                height,
                xerr=stats[:, 1],
                label=legend.format(F=filt.upper()) or None,
            )
            values = [
                ("" if np.isnan(m) else f"{m:,.0f}" if log else f"{m:.2f}") for m in stats[:, 0]
            ]  # zeros are drawn as numbers: a bar of 0 is none
            ax.bar_label(bars, labels=values, fontsize=7, padding=3)
        ax.set_title(title.format(F=filt.upper()), fontsize=10)
        ax.margins(x=0.2)  # room for the numbers
        ax.set_xlim(left=0)
        if log:
            ax.set_xscale("symlog", linthresh=1)
        if len(series) > 1:
            ax.legend(fontsize=8)
    axes[0].set_yticks(rows, names, fontsize=9)
    axes[0].invert_yaxis()
    seeds = max(len(t) for t in groups.values())
    trials = [t for group in groups.values() for t in group]
    tasks = ", ".join(sorted({t["task"] for t in trials}))
    lags = ", ".join(f"{xi:g}" for xi in sorted({t["xi"] for t in trials}))
    fig.suptitle(f"PPO on {tasks} (xi = {lags} s): mean ± std over up to {seeds} seeds")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, out, dpi=90)
    plt.close(fig)
    print(f"wrote {out}")
    return [ax.get_title() for ax in axes]
