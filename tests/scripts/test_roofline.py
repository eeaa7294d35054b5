"""The roofline benchmark counts the fused kernel's work in its compiled loop and measures the
machine beside it."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from lanekeep_env import compiled

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.skipif(compiled.numba is None, reason="the fast extra is missing")
def test_the_roofline_counts_the_vector_loop_and_bounds_the_kernel(tmp_path):
    out = tmp_path / "roofline.json"
    result = subprocess.run(
        [
            sys.executable,
            "scripts/benchmark_roofline.py",
            *("--episodes", "1024", "--rounds", "1"),
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    record = json.loads(out.read_text())
    count, roof = record["count"], record["roofline"]
    # 14 rows of the block loaded and stored per env-step, 8 bytes each way
    assert count["bytes_per_step"] == 14 * 8 * 2
    assert 50 < count["ops_per_step"] < 1000 and count["vector_width"] >= 2
    assert roof["bound"] in ("operations", "L1 bandwidth")
    assert 0 < roof["fraction_of_roofline"] < 1.5  # nothing runs far above its roofline
    assert "the kernel runs at" in result.stdout


def test_bad_arguments_are_refused_before_any_work():
    result = subprocess.run(
        [sys.executable, "scripts/benchmark_roofline.py", "--episodes", "10"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "at least one block" in result.stderr
