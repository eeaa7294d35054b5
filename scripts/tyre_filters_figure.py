"""The tyre-model filters as figures, drawn from a record saved by ``scripts/tyre_filters.py``.

* ``--sets``: the (y_R, psi) sections of the sets at three steerings, as Fig. 3 draws model
  (3)'s: where every corner is in the lane (grey), the tyre model's S~ (its lane CBF) and
  S_lc ∩ S~, and model (3)'s S_lc ∩ S~, each with its chassis in steady cornering.
* ``--map``: the robustness map's dynamic panel with the new filters: the share of
  adversarial episodes out of the lane for each filter, speed and tyres, one panel per period.

    python scripts/tyre_filters_figure.py [--results docs/results/tyre_filters.json]
        [--sets results/figures/tyre_sets.png] [--map results/figures/tyre_map.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra

SETS = {  # name in the record: (label, colour, filled)
    "corners": ("every corner in the lane", "0.85", True),
    "(3) S_lc ∩ S~": ("S_lc ∩ S~ of model (3)", "tab:blue", False),
    "S~": ("S~ of the tyre model", "tab:orange", False),
    "S_lc ∩ S~": ("S_lc ∩ S~ of the tyre model", "tab:orange", True),
}
FILTER_STYLES = {  # (barrier, model): (label, colour)
    ("cbf", "linear"): ("CBF", "tab:red"),
    ("lccbf", "linear"): ("LCCBF, model (3)", "tab:blue"),
    ("bscbf", "linear"): ("BSCBF, model (3)", "tab:green"),
    ("hocbf", "linear"): ("HOCBF", "tab:purple"),
    ("lccbf", "dynamic"): ("LCCBF, tyre model", "tab:orange"),
    ("bscbf", "dynamic"): ("BSCBF, tyre model", "tab:brown"),
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("docs/results/tyre_filters.json"))
    parser.add_argument("--sets", type=Path, default=Path("results/figures/tyre_sets.png"))
    parser.add_argument("--map", type=Path, default=Path("results/figures/tyre_map.png"))
    return parser.parse_args(argv)


def draw_sets(sections: dict[str, Any], out: Path) -> Path:
    y, psi = np.array(sections["y"]), np.degrees(sections["psi"])
    steering = sections["steering"]
    fig, panels = plt.subplots(1, len(steering), figsize=(4.0 * len(steering), 3.6), sharey=True)
    for k, (panel, e) in enumerate(zip(np.atleast_1d(panels), steering, strict=True)):
        for name, (label, colour, filled) in SETS.items():
            mask = np.array([[c == "1" for c in row] for row in sections["masks"][name][k]])
            inside = mask.T.astype(float)  # psi along the rows of the image
            if filled:
                panel.contourf(y, psi, inside, levels=[0.5, 1.5], colors=[colour], alpha=0.6)
            panel.contour(y, psi, inside, levels=[0.5], colors=[colour], linewidths=1.2)
            panel.plot([], [], color=colour, lw=6 if filled else 1.5, label=label)
        panel.set_title(f"e = {e:+g}")
        panel.set_xlabel("y_R (m)")
    np.atleast_1d(panels)[0].set_ylabel("psi (deg)")
    np.atleast_1d(panels)[0].legend(loc="lower left", fontsize=7, frameon=False)
    fig.suptitle(f"sets at {sections['V']:g} m/s, {sections['tyres']} tyres, chassis steady")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, out)
    plt.close(fig)
    return out


def draw_map(rows: list[dict[str, Any]], out: Path) -> Path:
    rows = [r for r in rows if r["part"] == "dynamic" and r["group"] == "adversarial"]
    periods = list(dict.fromkeys(r["dt"] for r in rows))
    settings = list(dict.fromkeys((r["V"], r["tyres"]) for r in rows))
    fig, panels = plt.subplots(1, len(periods), figsize=(6.0 * len(periods), 3.6), sharey=True)
    for panel, dt in zip(np.atleast_1d(panels), periods, strict=True):
        width = 0.8 / len(FILTER_STYLES)
        for j, (key, (label, colour)) in enumerate(FILTER_STYLES.items()):
            share = []
            for V, tyres in settings:
                at = [
                    r
                    for r in rows
                    if (r["dt"], r["V"], r["tyres"], r["filter"], r["filter_model"])
                    == (dt, V, tyres, *key)
                ]
                share.append(at[0]["violations"] / at[0]["episodes"] if at else np.nan)
            x = np.arange(len(settings)) + (j - len(FILTER_STYLES) / 2 + 0.5) * width
            panel.bar(x, share, width, color=colour, label=label)
            for xi, value in zip(x, share, strict=True):
                if value == 0.0:  # a bar of no height: say it is a measured 0, not a gap
                    panel.text(xi, 0.005, "0", color=colour, ha="center", va="bottom", fontsize=6)
        panel.set_xticks(range(len(settings)), [f"{V:g} m/s\n{t}" for V, t in settings])
        panel.set_title(f"dt = {dt:g} s, adversarial commands")
    np.atleast_1d(panels)[0].set_ylabel("share of episodes out of the lane")
    np.atleast_1d(panels)[0].legend(fontsize=7, frameon=False)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, out)
    plt.close(fig)
    return out


def load(path: Path) -> dict[str, Any]:
    """The record at ``path``, or SystemExit with one line saying why it is not one."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise SystemExit(f"--results {path}: {error}") from None
    rows = record.get("rows") if isinstance(record, dict) else None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "part" in r for r in rows):
        raise SystemExit(f"--results {path}: not a record of scripts/tyre_filters.py")
    if not rows and not record.get("sets"):
        raise SystemExit(f"--results {path}: the record holds nothing to draw")
    return record


def main(args: argparse.Namespace) -> list[Path]:
    record = load(args.results)
    drawn = []
    if record.get("sets"):
        drawn.append(draw_sets(record["sets"], args.sets))
    if any(r["part"] == "dynamic" for r in record["rows"]):
        drawn.append(draw_map(record["rows"], args.map))
    for path in drawn:
        print(f"wrote {path}")
    return drawn


if __name__ == "__main__":
    main(parse_args())
