"""OmniSafe's algorithms beside the project's safe RL on the track task: train, evaluate, record.

    make omnisafe-env       # once: OmniSafe 0.5.0's own environment, .venv-omnisafe (~1.7 GB)
    make safe-rl            # the project's runs, in results/safe_rl
    python scripts/omnisafe_benchmark.py --algos PPOLag CPO FOCOPS --seeds 0 1 2

Trains each OmniSafe algorithm and seed on ``LaneKeepLagTrack-v0`` (no filter) in
``.venv-omnisafe`` (``integrations/omnisafe/train.py``, ``--workers`` at a time, settings
matched to the project's PPO there), unless its folder under ``--out`` holds the run already.
Each exported policy is then evaluated by the project's engine on the cells the safe-RL sweep
evaluates its own policies on (1000 episodes from S_lc ∩ S~, seed 1, dt = 0.05 s, xi = 0.3 s),
with no filter and under LCCBF. The project's runs of the same cost limit come from the sweep's
folder (``--project``): both PPO-Lagrangians, PPO under LCCBF and LCCBF-PPO with the
intervention penalty c = 1.

Writes ``<out>/benchmark.json``: the settings, and one row per run: its method, seed, training
cost (violating steps), seconds, final return and episode cost (the mean of the last 50
episodes: the window OmniSafe logs), learning curves (return and episode cost, each the mean
of the last 50 episodes, at each 1024-step rollout) and the evaluations (``none_*``,
``lccbf_*``). ``scripts/omnisafe_figure.py`` draws it and prints the table. Its ``seconds``
count this command's own work: OmniSafe runs that ``--out`` already held are not trained again.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ALGORITHMS = ("PPOLag", "TRPOLag", "FOCOPS", "CUP", "CPO", "PCPO")
"""What ``integrations/omnisafe/train.py`` trains (``integrations.omnisafe.task.ALGORITHMS``:
that package is not installed in the project's venv, so the names are repeated, and tested)."""
ROLLOUT = 1024  # steps an OmniSafe epoch: integrations.omnisafe.task.ROLLOUT, tested
OMNISAFE_PYTHON = Path(".venv-omnisafe/bin/python")
TRAIN = Path("integrations/omnisafe/train.py")
WINDOW = 50  # episodes in a training return or cost: the window OmniSafe 0.5 logs
SAFE_RL = "make safe-rl trains d = 2 and 20, seeds 0 to 2, 100k steps"
EVALUATED = ("violation_rate", "mean_tracking_error", "filter_active_fraction", "singular_rate")
PROJECT = {  # the method, and its trial's name in the safe-RL sweep
    "PPO-Lagrangian": "track_none_xi0.3_d{d:g}_ppolag_s{seed}",
    "PPO-Lagrangian (shaped)": "track_none_xi0.3_d{d:g}_s{seed}",
    "LCCBF-PPO": "track_lccbf_xi0.3_s{seed}",
    "LCCBF-PPO, c = 1": "track_lccbf_xi0.3_c1_s{seed}",
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--algos", nargs="+", default=["PPOLag", "CPO", "FOCOPS"], choices=list(ALGORITHMS)
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument(
        "--steps", type=int, default=100_000, help="OmniSafe's budget, in whole 1024-step epochs"
    )
    parser.add_argument("--cost-limit", type=float, default=2.0, help="violating steps an episode")
    parser.add_argument("--episodes", type=int, default=1000, help="evaluation episodes a cell")
    parser.add_argument("--workers", type=int, default=2, help="trainings and cells at a time")
    parser.add_argument("--out", type=Path, default=Path("results/omnisafe"), help="its runs")
    parser.add_argument(
        "--project", type=Path, default=Path("results/safe_rl"), help="the safe-RL sweep's folder"
    )
    parser.add_argument("--omnisafe-python", type=Path, default=OMNISAFE_PYTHON)
    args = parser.parse_args(argv)
    if not args.omnisafe_python.is_file():
        parser.error(
            f"{args.omnisafe_python}: missing; make omnisafe-env builds OmniSafe's environment"
        )
    if args.steps < ROLLOUT or min(args.episodes, args.workers) < 1:
        parser.error(f"--steps must be >= {ROLLOUT} (an epoch), --episodes and --workers >= 1")
    if not 0 <= args.cost_limit < float("inf"):
        parser.error(f"--cost-limit {args.cost_limit}: a finite number >= 0")
    try:
        check_project(args)
    except ValueError as error:
        parser.error(str(error))
    return args


def check_project(args: argparse.Namespace) -> None:
    """A ValueError unless the sweep holds each project trial, evaluated on ``--episodes``
    episodes with and without LCCBF; a warning where they trained for another budget."""
    for name in project_trials(args):
        folder = args.project / "trials" / name
        if not (folder / "evaluations.json").is_file():
            raise ValueError(f"{args.project}: no evaluated trial {name} ({SAFE_RL})")
        evaluations = json.loads((folder / "evaluations.json").read_text())
        counts = {evaluations.get(key, {}).get("episodes") for key in ("none", "lccbf")}
        if counts != {args.episodes}:
            raise ValueError(f"{folder}: evaluated on {counts} episodes, not {args.episodes}")
        trained = json.loads((folder / "run.json").read_text())["timesteps_trained"]
        if abs(trained - args.steps) > ROLLOUT:
            warnings.warn(
                f"{name} trained {trained} steps, OmniSafe's runs get {args.steps}: their rows "
                "do not compare",
                stacklevel=2,
            )


def project_trials(args: argparse.Namespace) -> dict[str, tuple[str, int]]:
    """The sweep's trial names, each with its method and seed."""
    return {
        pattern.format(d=args.cost_limit, seed=seed): (method, seed)
        for method, pattern in PROJECT.items()
        for seed in args.seeds
    }


def run_folder(args: argparse.Namespace, algo: str, seed: int) -> Path:
    return args.out / f"{algo}_d{args.cost_limit:g}_s{seed}"


def train(args: argparse.Namespace, algo: str, seed: int) -> None:
    """One OmniSafe run in its environment, unless its folder holds it with these settings."""
    out = run_folder(args, algo, seed)
    record = out / "run.json"
    wanted = {"algo": algo, "seed": seed, "steps": args.steps, "cost_limit": args.cost_limit}
    if record.is_file() and all(
        json.loads(record.read_text()).get(k) == v for k, v in wanted.items()
    ):
        return
    command = [str(args.omnisafe_python), str(TRAIN), "--algo", algo, "--seed", str(seed)]
    command += ["--steps", str(args.steps), "--cost-limit", str(args.cost_limit), "--out", str(out)]
    print("training", out.name, flush=True)
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")


def windowed(episodes: list[tuple[int, float]], ends: list[int]) -> list[float | None]:
    """At each step count of ``ends``, the mean of the last `WINDOW` episodes ended by then."""
    out: list[float | None] = []
    for end in ends:
        done = [value for t, value in episodes if t <= end][-WINDOW:]
        out.append(float(np.mean(done)) if done else None)
    return out


def omnisafe_row(args: argparse.Namespace, algo: str, seed: int) -> dict[str, Any]:
    """An OmniSafe run's training figures and curves, from its ``run.json`` and progress log."""
    out = run_folder(args, algo, seed)
    run = json.loads((out / "run.json").read_text())
    with (out / "progress.csv").open() as file:
        log = list(csv.DictReader(file))
    steps = [int(float(r["TotalEnvSteps"])) for r in log]
    returns = [float(r["Metrics/EpRet"]) for r in log]
    costs = [float(r["Metrics/EpCost"]) for r in log]
    return {
        "method": f"OmniSafe {algo}",
        "seed": seed,
        "train_steps": run["train_steps"],
        "train_violation_steps": run["train_cost"],
        "train_seconds": run["train_seconds"],
        "final_return": returns[-1],
        "final_episode_cost": costs[-1],
        "curve_steps": steps,
        "return_curve": returns,
        "cost_curve": costs,
    }


def project_row(args: argparse.Namespace, name: str, method: str, seed: int) -> dict[str, Any]:
    """A project run's training figures, curves and evaluations, from the sweep's folder."""
    folder = args.project / "trials" / name
    run = json.loads((folder / "run.json").read_text())
    ends = list(range(ROLLOUT, run["timesteps_trained"] + 1, ROLLOUT))
    returns = windowed([tuple(p) for p in run["learning_curve"]], ends)
    costs = windowed([tuple(p) for p in run["cost_curve"]], ends)
    evaluations = json.loads((folder / "evaluations.json").read_text())
    row: dict[str, Any] = {
        "method": method,
        "seed": seed,
        "train_steps": run["timesteps_trained"],
        "train_violation_steps": run["safety"]["violation_steps"],
        "train_seconds": run["train_seconds"],
        "final_return": returns[-1],
        "final_episode_cost": costs[-1],
        "curve_steps": ends,
        "return_curve": returns,
        "cost_curve": costs,
    }
    for deployment in ("none", "lccbf"):  # their episode counts: checked by check_project
        row |= {f"{deployment}_{key}": evaluations[deployment][key] for key in EVALUATED}
    return row


def evaluate_omnisafe(args: argparse.Namespace, rows: list[dict[str, Any]]) -> None:
    """Adds each OmniSafe policy's evaluations to its row (`MLPPolicy` in the sweep's cells)."""
    from agents.controllers.mlp import MLPPolicy
    from agents.evaluation import Cell
    from agents.experiments import distributed

    cells, where = [], []
    for row in rows:
        algo = row["method"].removeprefix("OmniSafe ")
        policy = MLPPolicy(run_folder(args, algo, row["seed"]) / "policy.npz")
        for deployment in ("none", "lccbf"):
            cells.append(
                Cell(
                    controller=policy,
                    filter=deployment,
                    xi=0.3,
                    dt=0.05,
                    task="track",
                    init_set="lccbf",
                    episodes=args.episodes,
                    seed=1,
                )
            )  # as agents.experiments.sweep.Deployment.cell makes the sweep's
            where.append((row, deployment))
    for (row, deployment), result in zip(
        where, distributed.evaluate_cells(cells, "numpy", None, args.workers), strict=True
    ):
        row |= {f"{deployment}_{key}": result[key] for key in EVALUATED}


def main(args: argparse.Namespace) -> None:
    started = time.perf_counter()
    jobs = [(algo, seed) for algo in args.algos for seed in args.seeds]
    with ThreadPoolExecutor(args.workers) as pool:  # each training is its own process
        list(pool.map(lambda job: train(args, *job), jobs))
    rows = [omnisafe_row(args, algo, seed) for algo, seed in jobs]
    evaluate_omnisafe(args, rows)
    rows += [project_row(args, n, m, s) for n, (m, s) in project_trials(args).items()]
    settings = {
        key: (str(value) if isinstance(value, Path) else value) for key, value in vars(args).items()
    }
    seconds = time.perf_counter() - started  # runs reused from --out are not in it
    result = {"settings": settings, "seconds": seconds, "rows": rows}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "benchmark.json").write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out / 'benchmark.json'} ({len(rows)} runs)")


if __name__ == "__main__":
    main(parse_args())
