"""The states the rate-aware LCCBF serves, drawn from a run saved by ``scripts/rate_limit.py``.

One panel per steering-rate limit: the starts of S_lc ∩ S~ in the `(y_R, psi)` plane, coloured
by the steering `e` they start with where the filter served them (no singular update under any
of the five command patterns), grey crosses where it did not. The black ellipse is the lane's
`h = 0` of (13); the red one the slice at `e = 0` of the set the rate-invariant filter is
proven to serve (`lanekeep_env.model.rate_invariant`), where the run has it.

    python scripts/rate_limit_figure.py [--results docs/results/rate_limit.json]
        [--figure results/figures/rate_limit.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from agents.reporting.files import save_figure_atomic
from lanekeep_env.core import extras
from lanekeep_env.core.params import Params

plt = extras.pyplot("drawing")  # matplotlib on Agg, or an ImportError naming the plot extra

AWARE = "rate-aware LCCBF"
INVARIANT = "rate-invariant LCCBF, from its set"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("docs/results/rate_limit.json"))
    parser.add_argument("--figure", type=Path, default=Path("results/figures/rate_limit.png"))
    return parser.parse_args(argv)


def main(args: argparse.Namespace) -> Path:
    record = json.loads(args.results.read_text())
    if not isinstance(record, dict) or not {"rows", "starts"} <= set(record):
        raise SystemExit(f"--results {args.results}: not a run saved by scripts/rate_limit.py")
    starts = np.array(record["starts"])
    rows = [r for r in record["rows"] if r["filter"] == AWARE]
    fig, panels = plt.subplots(1, len(rows), squeeze=False, figsize=(4.2 * len(rows), 3.8))
    sets = {r["rate"]: r["set"] for r in record["rows"] if r["filter"] == INVARIANT}
    for panel, row in zip(panels.flat, rows, strict=True):
        draw_panel(panel, starts, row)
        if row["rate"] in sets:
            panel.plot(*set_slice(sets[row["rate"]]), color="tab:red", lw=1.0)
    proven = "; red: the set proven served, at e = 0" if sets else ""
    fig.suptitle(
        f"States of S_lc ∩ S~ the rate-aware LCCBF serves (dt = {record['dt']:g} s){proven}"
    )
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    save_figure_atomic(fig, args.figure, dpi=100, metadata={"Software": None})
    plt.close(fig)
    print(f"wrote {args.figure}")
    return args.figure


def draw_panel(panel: Any, starts: np.ndarray, row: dict[str, Any]) -> None:
    """One rate: served starts coloured by `e`, the rest grey, and the lane's ellipse."""
    served = np.array(row["served_mask"], dtype=bool)
    y, psi, e = starts.T
    panel.scatter(y[~served], psi[~served], s=5, marker="x", lw=0.5, color="0.7")
    shown = panel.scatter(
        y[served], psi[served], s=4, c=e[served], cmap="viridis", vmin=-0.5, vmax=0.5
    )
    panel.plot(*lane_ellipse(Params()), color="black", lw=0.8)
    panel.set_title(f"{row['rate']:g} rad/s: {row['served']:.0%} served")
    panel.set_xlabel("y_R (m)")
    panel.set_ylabel("psi (rad)")
    panel.figure.colorbar(shown, ax=panel, label="e at the start")


def set_slice(kept: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Points of the invariant set's boundary `z'Xz = c` at `e = 0`, in the `(y_R, psi)` plane."""
    block = np.array(kept["X"])[:2, :2]
    angle = np.linspace(0.0, 2.0 * np.pi, 400)
    ray = np.stack([np.cos(angle), 0.2 * np.sin(angle)])
    y, psi = ray * np.sqrt(kept["level"] / np.einsum("in,ij,jn->n", ray, block, ray))
    return y, psi


def lane_ellipse(p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Points of `h = 0` of (13) in the `(y_R, psi)` plane, along rays from its centre."""
    a, b, c, d = p.lane_cbf_coefficients
    angle = np.linspace(0.0, 2.0 * np.pi, 400)
    ray = np.stack([np.cos(angle), 0.2 * np.sin(angle)])
    quadratic = -(c * ray[0] ** 2 + b * ray[0] * ray[1] + a * ray[1] ** 2)
    y, psi = ray * np.sqrt(d / quadratic)
    return y, psi


if __name__ == "__main__":
    main(parse_args())
