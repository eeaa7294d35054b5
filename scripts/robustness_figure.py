"""The robustness map as a figure, drawn from a map saved by ``scripts/robustness.py``.

The share of episodes out of the lane against each mismatch, one line per filter.

One panel per axis. Each point pools the nominal controller's and the adversarial commands'
episodes; the y axis is linear below 1e-3 and logarithmic above, so that 0 and a handful of
episodes in 10^4 both show. The dashed line is LCCBF with the smallest tried margin that kept
every episode in the lane (its value, in m, is written by the point), or the largest tried where
none did; the triangles, where no margin was enough at Table I's gain, are LCCBF with the gain
``gamma = 10/s`` and its own restoring margin. With ``--remedies`` (a record of
``scripts/remedies.py``), the remedies of docs/guarantees.md on the map's axes that record has
(the every-instant LCCBF given the rate limit, the gusts' bound, or the input-to-state-safe
term) are drawn beside them, as open markers.

    python scripts/robustness_figure.py [--results docs/results/robustness.json]
        [--remedies docs/results/remedies.json]
        [--figure results/figures/robustness.png]   # docs/figures/robustness.png by make demo
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra

TITLES = {
    "lag": "(a) lag the filter assumes / the car's",
    "speed": "(b) speed (the filter knows it)",
    "dynamic": "(c) dynamic single-track model",
    "rate": "(d) steering-rate limit",
    "disturbance": "(e) lateral-velocity gusts",
    "noise": "(f) observation noise on y_R",
}
STYLES = {  # filter: (label, colour)
    "none": ("no filter", "tab:gray"),
    "cbf": ("CBF (lag-free)", "tab:red"),
    "lccbf": ("LCCBF", "tab:blue"),
    "bscbf": ("BSCBF", "tab:green"),
    "hocbf": ("HOCBF", "tab:purple"),
}
REMEDY_STYLES = {  # remedy: (label, colour, marker)
    "rate-aware": ("every-instant LCCBF, rate-aware", "tab:olive", "D"),
    "bound given": ("every-instant LCCBF, bound given", "tab:orange", "v"),
    "ISSf": ("every-instant LCCBF, ISSf", "tab:brown", "P"),
}
FLOOR = 1e-3  # below it the y axis is linear


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("docs/results/robustness.json"))
    parser.add_argument("--remedies", type=Path, default=None, help="scripts/remedies.py's record")
    parser.add_argument("--figure", type=Path, default=Path("results/figures/robustness.png"))
    return parser.parse_args(argv)


def main(args: argparse.Namespace) -> Path:
    record = json.loads(args.results.read_text())
    if not isinstance(record, dict) or "rows" not in record:
        raise SystemExit(f"--results {args.results}: not a map saved by scripts/robustness.py")
    every = [r for r in record["rows"] if "refused" not in r]
    rows = [r for r in every if r.get("gamma") is None]
    stiff = [r for r in every if r.get("gamma") is not None]
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    remedies = remedy_rows(args.remedies)
    columns = min(3, len(axes))
    lines = -(-len(axes) // columns)
    fig, panels = plt.subplots(
        lines, columns, squeeze=False, figsize=(max(4.2 * columns, 9.0), 3.4 * lines)
    )
    for panel, axis in zip(panels.flat, axes, strict=False):
        draw_axis(panel, [r for r in rows if r["axis"] == axis], axis)
        draw_stiffer(panel, [r for r in stiff if r["axis"] == axis])
        draw_remedies(panel, [r for r in remedies if r["axis"] == axis])
    for panel in list(panels.flat)[len(axes) :]:
        panel.set_visible(False)
    legend: dict[str, Any] = {}
    for panel in panels.flat:  # every label once, whichever panel drew it
        for handle, label in zip(*panel.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    fig.legend(
        list(legend.values()),
        list(legend),
        loc="lower center",
        ncol=min(len(legend), 4),
        frameon=False,
    )
    fig.suptitle(
        f"Episodes out of the lane, {2 * record['episodes']:,} a point "
        "(nominal controller and adversarial commands)"
    )
    fig.tight_layout(rect=(0, 0.09, 1, 0.95))
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, args.figure, dpi=100, metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {args.figure}")
    return args.figure


def remedy_rows(path: Path | None) -> list[dict[str, Any]]:
    """The rows of a record of ``scripts/remedies.py`` but today's (the map has those), or none."""
    if path is None:
        return []
    record = json.loads(path.read_text())
    if not isinstance(record, dict) or "rows" not in record:
        raise SystemExit(f"--remedies {path}: not a record saved by scripts/remedies.py")
    return [r for r in record["rows"] if r["remedy"] != "today"]


def draw_remedies(panel: Any, rows: list[dict[str, Any]]) -> None:
    """Each remedy's pooled share out of the lane at the settings it was run at."""
    for remedy in dict.fromkeys(r["remedy"] for r in rows):
        label, colour, marker = REMEDY_STYLES[remedy]
        indices = sorted({r["index"] for r in rows if r["remedy"] == remedy})
        shares = []
        for index in indices:
            at = [r for r in rows if r["remedy"] == remedy and r["index"] == index]
            shares.append(sum(r["violations"] for r in at) / sum(r["episodes"] for r in at))
        panel.plot(
            indices, shares, marker, color=colour, mfc="none", ms=7, mew=1.5, zorder=4, label=label
        )


def series(rows: list[dict[str, Any]], flt: str, margin: float | None) -> list[float]:
    """The pooled share out of the lane at each setting (index order), for ``flt`` at
    ``margin``; ``margin=None`` picks, per setting, LCCBF's restoring margin."""
    shares = []
    for index in sorted({r["index"] for r in rows}):
        at = [r for r in rows if r["index"] == index and r["filter"] == flt]
        chosen = restoring(at) if margin is None else [r for r in at if r["margin"] == margin]
        episodes = sum(r["episodes"] for r in chosen)
        shares.append(sum(r["violations"] for r in chosen) / episodes)
    return shares


def restoring(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows (both groups) at the smallest margin with no episode out, else the largest."""
    margins = sorted({r["margin"] for r in rows})
    for margin in margins:
        at = [r for r in rows if r["margin"] == margin]
        if len(at) == 2 and all(r["violations"] == 0 for r in at):
            return at
    return [r for r in rows if r["margin"] == margins[-1]]


def draw_stiffer(panel: Any, rows: list[dict[str, Any]]) -> None:
    """LCCBF at the stiffer gain, with its restoring margin, where the map searched it."""
    if not rows:
        return
    indices = sorted({r["index"] for r in rows})
    shares = []
    for index in indices:
        chosen = restoring([r for r in rows if r["index"] == index])
        shares.append(sum(r["violations"] for r in chosen) / sum(r["episodes"] for r in chosen))
        label_margin(panel, chosen[0]["margin"], (index, shares[-1]), "tab:cyan", below=True)
    panel.plot(
        indices,
        shares,
        "^",
        color="tab:cyan",
        ms=6,
        zorder=4,
        label=f"LCCBF, γ = {rows[0]['gamma']:g}/s, with a margin",
    )


def label_margin(
    panel: Any, margin: float, point: tuple[float, float], colour: str, below: bool
) -> None:
    """``margin`` written beside its point, on a white ground so that no line crosses it: the
    gain's (``below``) under the point, the margin line's above, so that two at one setting
    do not meet."""
    panel.annotate(
        f"{margin:g} m",
        point,
        textcoords="offset points",
        xytext=(0, -12 if below else 8),
        ha="center",
        va="top" if below else "bottom",
        fontsize=7,
        color=colour,
        zorder=5,
        bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85},
    )


def draw_axis(panel: Any, rows: list[dict[str, Any]], axis: str) -> None:
    labels = [r["label"] for r in sorted(rows, key=lambda r: r["index"])]
    labels = list(dict.fromkeys(labels))
    x = list(range(len(labels)))
    for flt, (label, colour) in STYLES.items():
        if any(r["filter"] == flt for r in rows):
            panel.plot(
                x,
                series(rows, flt, 0.0),
                "o-",
                color=colour,
                label=label,
                ms=4,
                zorder=3 if flt == "lccbf" else 2,
                lw=2 if flt == "lccbf" else 1.5,
            )
    if any(r["filter"] == "lccbf" and r["margin"] > 0 for r in rows):
        restored = series(rows, "lccbf", None)
        panel.plot(
            x, restored, "s--", color="tab:blue", mfc="white", ms=5, label="LCCBF with a margin"
        )
        for i in x:
            at = [r for r in rows if r["index"] == i and r["filter"] == "lccbf"]
            margin = restoring(at)[0]["margin"]
            if margin:
                label_margin(panel, margin, (i, restored[i]), "tab:blue", below=False)
    panel.set_yscale("symlog", linthresh=FLOOR)
    panel.set_ylim(-FLOOR, 1.5)  # room under 0 for the gain's margins
    panel.set_xticks(x, labels, rotation=30 if len(labels) > 4 else 0, fontsize=8)
    panel.set_title(TITLES.get(axis, axis), fontsize=10)
    panel.grid(alpha=0.3)


if __name__ == "__main__":
    main(parse_args())
