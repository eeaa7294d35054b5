"""The safe-RL comparison from a sweep's table: a Markdown table and a figure, over seeds.

    python scripts/safe_rl_figure.py --results results/safe_rl/results.json
    python scripts/safe_rl_figure.py   # draws docs/results/' table into results/figures/
    python scripts/safe_rl_figure.py --figure docs/figures/safe_rl.png   # the docs' figure

Reads the `results.json` that `agents.sweep` writes (one row per trial), groups the trials
by variant (everything but the seed), prints the Markdown table of docs/safe_rl.md and draws four
panels: violating steps during training; the violation rate deployed with and without the
filter; the tracking error with the filter; how often the filter acts, in training and
deployed. `--filter` names the deployment filter the table calls "with filter".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from agents.figures import safe_rl
from lanekeep_env.model.design import RULES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=safe_rl.DOCS_RESULTS)
    parser.add_argument("--figure", type=Path, default=safe_rl.FIGURE)
    parser.add_argument(
        "--filter",
        default="lccbf",
        choices=RULES,
        help="the deployment the table calls 'with filter'",
    )
    args = parser.parse_args(argv)
    if args.figure.suffix not in (".png", ".pdf", ".svg"):
        parser.error(f"--figure {args.figure}: needs a .png, .pdf or .svg name")
    return args


def main(args: argparse.Namespace) -> str:
    groups = safe_rl.variants(json.loads(args.results.read_text()))
    if not any(f"{args.filter}_violation_rate" in t for g in groups.values() for t in g):
        raise ValueError(f"--filter {args.filter}: no trial was evaluated under it")
    table = safe_rl.markdown(groups, args.filter)
    print(table)
    safe_rl.draw(groups, args.filter, args.figure)
    return table


if __name__ == "__main__":
    try:
        main(parse_args())
    except ValueError as error:  # not a sweep's table, or one that mixes evaluations
        raise SystemExit(f"error: {error}") from None
