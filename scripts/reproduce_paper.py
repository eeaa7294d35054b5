"""Draw the paper's Figures 2-5 from simulations of its scenario (Table I).

First simulates the recorded initial states of ``lanekeep_env.core.scenario`` with the nominal
controller (4) and each filter, using the paper's instantaneous filter (10)-(11), and saves the
trajectories to ``<results>/paper_trajectories.npz``; then draws every figure from that file
into ``--figures`` (``paper_sets.py`` draws Figs. 2-3, ``paper_figures.py`` Figs. 4-5):

* fig2_lag_free_cbf.png: S and the lag-free filter with and without lag; S~ = S x R;
* fig3_safe_sets.png: S_lc (for several lags), S_bs and S_ho against S~, sliced at e = 0 and
  stacked over e, with the safe domains in green;
* fig4_trajectories.png: the filters' trajectories over their sets from one state, with gray
  ones from outside the safe domains; steering and barriers; HOCBF stopped where it is singular;
* fig5_paths.png: the paths in (x_R, y_R) between the lane boundaries, with the bounding box.

A run with a lag-aware filter stops after the first step at which the filter is singular (no
command within the steering limit meets its CBF condition), as the paper's simulations do.

    python scripts/reproduce_paper.py [--figures results/figures] [--results results]

``make demo`` redraws the docs' copies with ``--figures docs/figures``.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

import lanekeep_env  # noqa: F401  (registers LaneKeepLag-v0)
from agents.figures import paper_runs  # the plot extra, named if missing


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figures", type=Path, default=Path("results/figures"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--dt", type=float, default=0.01)
    return parser.parse_args(argv)


def main(args: argparse.Namespace) -> dict[str, Mapping[str, object]]:
    """Simulate, save, then draw each figure from the saved file; returns what each drew."""
    return paper_runs.reproduce(args.figures, args.results, args.dt)


if __name__ == "__main__":
    main(parse_args())
