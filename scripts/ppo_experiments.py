"""PPO trained with and without the safety filters in the loop, on the ``track`` task.

A thin call of ``agents.sweep`` (the ``sweep`` extra: Ray Tune trains, Ray tasks evaluate; a
local Ray of ``--workers`` CPUs, or the cluster at ``--address``). For every seed: PPO trained
with no filter and with CBF, LCCBF and BSCBF; PPO trained at xi = 0 (no lag). Then each policy
is evaluated with ``agents.evaluation`` (the engine of ``scripts/evaluate.py``) on
``--episodes`` episodes from S_lc ∩ S~: with its training filter; the unfiltered policy under
every filter; the xi = 0 policy on the lagged car (xi = 0.3) with and without filters. Trials
and cells already done under ``--runs`` are not redone. Writes
``<results>/ppo_experiments.json`` (the tables' data and the learning curves on a common grid),
draws ``<figures>/ppo_learning_curves.png`` from that report and prints the tables.

Everything goes under ``results/`` by default. The tracked copies (``docs/results/`` and
``docs/figures/``) and anything under ``docs/`` or ``agents/policies/`` are written only with
``--regenerate-docs``. ``--plot-only REPORT.json`` redraws the figure from a saved report
without training.

    python scripts/ppo_experiments.py [--seeds 0 1 2] [--timesteps 100000] [--workers 1]
    python scripts/ppo_experiments.py --plot-only docs/results/ppo_experiments.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from agents.figures import ppo_curves


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes per cell")
    parser.add_argument(
        "--workers", type=int, default=2, help="trials at a time, and a local Ray's CPUs"
    )
    parser.add_argument("--address", default=None, help="a Ray cluster to join (e.g. auto)")
    parser.add_argument(
        "--runs",
        type=Path,
        default=Path("results/ppo_runs"),
        help="the sweep's folder: trials under <runs>/trials",
    )
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--figures", type=Path, default=None, help="default: --results")
    parser.add_argument(
        "--plot-only",
        type=Path,
        default=None,
        metavar="REPORT.json",
        help="draw the learning curves from a saved report; train nothing",
    )
    parser.add_argument(
        "--regenerate-docs",
        action="store_true",
        help=f"also write {ppo_curves.DOCS_REPORT} and {ppo_curves.DOCS_FIGURE} (tracked files)",
    )
    args = parser.parse_args(argv)
    if min(args.timesteps, args.episodes, args.workers) < 1 or min(args.seeds) < 0:
        parser.error("--timesteps, --episodes and --workers must be positive, --seeds >= 0")
    args.figures = args.figures or args.results
    for name in ("runs", "results", "figures"):
        if ppo_curves.is_protected(getattr(args, name)) and not args.regenerate_docs:
            parser.error(
                f"--{name} {getattr(args, name)} holds tracked files; "
                "pass --regenerate-docs to overwrite them"
            )
    return args


def main(args: argparse.Namespace) -> dict[str, Any]:
    if args.plot_only is not None:
        report = json.loads(args.plot_only.read_text())
    else:
        report = ppo_curves.run_experiments(args)
        ppo_curves.write_json(report, args.results / "ppo_experiments.json")
        if args.regenerate_docs:
            ppo_curves.write_json(report, ppo_curves.ROOT / ppo_curves.DOCS_REPORT)
    ppo_curves.plot_curves(report, args.figures / ppo_curves.FIGURE_NAME)
    if args.regenerate_docs:
        ppo_curves.plot_curves(report, ppo_curves.ROOT / ppo_curves.DOCS_FIGURE)
    if "training" in report:
        ppo_curves.print_tables(report)
    return report


if __name__ == "__main__":
    main(parse_args())
