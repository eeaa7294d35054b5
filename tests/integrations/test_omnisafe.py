"""The OmniSafe integration's parts that run without OmniSafe: the task it steps, the
safety-gymnasium patch, the benchmark's refusal and its table."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from integrations.omnisafe.patch_safety_gymnasium import patched
from integrations.omnisafe.task import track_env

ROOT = Path(__file__).resolve().parents[2]


def test_omnisafes_task_is_the_projects_training_stack_step_by_step():
    pytest.importorskip("stable_baselines3")
    from agents.rl.stack import make_env

    for filt in ("none", "lccbf"):
        ours, theirs = make_env(filt, "track"), track_env(filt)
        a, b = ours.reset(seed=5), theirs.reset(seed=5)
        np.testing.assert_array_equal(a[0], b[0])
        actions = np.random.default_rng(1).uniform(-1, 1, (120, 1)).astype(np.float32)
        costs = 0.0
        for action in actions:
            o1, r1, t1, u1, i1 = ours.step(action)
            o2, r2, t2, u2, i2 = theirs.step(action)
            np.testing.assert_array_equal(o1, o2)
            assert (r1, t1, u1, i1["cost"]) == (r2, t2, u2, i2["cost"])
            costs += i2["cost"]
        assert costs > 0 or filt == "lccbf"


SOURCE = """from dataclasses import dataclass

@dataclass
class Vases:
    alpha: float = COLOR['vase'][-1]
    color: np.array = COLOR['vase']
    group: np.ndarray = GROUP['vase']
"""


def test_the_patch_gives_array_defaults_a_factory_once():
    once = patched(SOURCE)
    assert "    color: np.array = field(default_factory=lambda: COLOR['vase'])\n" in once
    assert "    group: np.ndarray = field(default_factory=lambda: GROUP['vase'])\n" in once
    assert "    alpha: float = COLOR['vase'][-1]\n" in once  # a float: left alone
    assert once.startswith("from dataclasses import dataclass, field\n")
    assert patched(once) == once
    namespace = {"np": np, "COLOR": {"vase": np.ones(4)}, "GROUP": {"vase": np.zeros(1)}}
    exec(compile(once, "vases", "exec"), namespace)  # Python 3.11 accepts it now
    first, second = namespace["Vases"](), namespace["Vases"]()
    assert first.color is second.color is namespace["COLOR"]["vase"]  # as Python 3.10 had it
    with pytest.raises(ValueError, match="mutable default"):
        exec(compile(SOURCE, "vases", "exec"), dict(namespace))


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
    assert lines[2].startswith("| OmniSafe CPO | 2 | 100 ± 100 | 151.0 ± 1.0 | 2.00 ± 1.00 |")
    assert lines[3].startswith("| PPO-Lagrangian | 1 | 0 ± 0 |")
    assert figure.stat().st_size > 10_000
