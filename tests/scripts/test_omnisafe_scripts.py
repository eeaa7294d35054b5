"""The OmniSafe benchmark's commands, and the corrected-steps count: what runs without OmniSafe."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_the_benchmark_needs_omnisafes_environment(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "scripts/omnisafe_benchmark.py",
            "--omnisafe-python",
            str(tmp_path / "py"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert (
        result.returncode == 2
        and "make omnisafe-env builds OmniSafe's environment" in result.stderr
    )


def test_the_benchmarks_table_and_figure_come_from_its_results(tmp_path):
    pytest.importorskip("matplotlib")

    def run(method, seed, cost):
        return {
            "method": method,
            "seed": seed,
            "train_steps": 99_328,
            "train_violation_steps": 100 * seed,
            "train_seconds": 30.0,
            "final_return": 150.0 + seed,
            "final_episode_cost": cost,
            "none_violation_rate": 0.5,
            "none_mean_tracking_error": 0.3,
            "lccbf_violation_rate": 0.0,
            "lccbf_mean_tracking_error": 0.4,
            "lccbf_filter_active_fraction": 0.2,
            "curve_steps": [1024, 2048],
            "return_curve": [None, 140.0 + seed],
            "cost_curve": [None, cost],
        }

    rows = [run("OmniSafe CPO", 0, 1.0), run("OmniSafe CPO", 2, 3.0), run("PPO-Lagrangian", 0, 0.0)]
    results = tmp_path / "benchmark.json"
    results.write_text(json.dumps({"settings": {}, "rows": rows}))
    figure = tmp_path / "f.png"
    done = subprocess.run(
        [sys.executable, "scripts/omnisafe_figure.py", "--results", results, "--figure", figure],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    lines = done.stdout.splitlines()
    assert lines[2].startswith(
        "| OmniSafe CPO | 2 | 99328 ± 0 | 100 ± 100 | 151.0 ± 1.0 | 2.00 ± 1.00 |"
    )
    assert lines[3].startswith("| PPO-Lagrangian | 1 | 99328 ± 0 | 0 ± 0 |")
    assert figure.stat().st_size > 10_000


def test_the_benchmark_names_what_the_training_takes():
    import importlib.util

    from integrations.omnisafe import task

    spec = importlib.util.spec_from_file_location("bench", ROOT / "scripts/omnisafe_benchmark.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert tuple(task.ALGORITHMS) == bench.ALGORITHMS and bench.ROLLOUT == task.ROLLOUT


def test_corrected_steps_counts_where_the_mean_lies_beyond_the_bound():
    pytest.importorskip("stable_baselines3")
    done = subprocess.run(
        [
            sys.executable,
            "scripts/corrected_steps.py",
            "agents/policies/track_lccbf",
            "--episodes",
            "2",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    corrected, share = done.stdout.split(": ")[1].split(
        " corrected steps, the mean beyond the bound at "
    )
    assert int(corrected) > 50 and 0.0 < float(share.rstrip("%\n")) <= 100.0
