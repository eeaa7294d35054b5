"""The scripts run end to end and write what they print."""

import json
import subprocess
import sys
from pathlib import Path

from lanekeep_env.scenario import PAPER_STATES

ROOT = Path(__file__).resolve().parents[1]


def test_compare_prints_and_writes_the_table(tmp_path):
    out = tmp_path / "compare.json"
    result = subprocess.run(
        [sys.executable, "scripts/compare.py", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "left lane?" in result.stdout and "singular" in result.stdout
    rows = json.loads(out.read_text())["rows"]
    by_key = {(r["scenario"], r["filter"]): r for r in rows}
    assert len(rows) == len(PAPER_STATES) * 5
    assert all(by_key[(s, "none")]["left_lane"] for s, _ in by_key)
    assert not any(by_key[(s, f)]["left_lane"] for s, f in by_key if f in ("lccbf", "bscbf"))
    assert by_key[("centre-steered", "hocbf")]["singular"]


def test_benchmark_runs_and_reports_medians(tmp_path):
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [
            sys.executable,
            "scripts/benchmark.py",
            "--steps",
            "300",
            "--rounds",
            "1",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "CartPole-v1" in result.stdout
    medians = json.loads(out.read_text())["medians"]
    assert set(medians) >= {"CartPole-v1", "LaneKeepLag-v0", "LaneKeepLag-v0 + LCCBFFilter"}
    assert all(rate > 0 for rate in medians.values())


def test_reproduce_paper_draws_every_figure_from_saved_results(tmp_path):
    subprocess.run(
        [sys.executable, "scripts/reproduce_paper.py", "--figures", str(tmp_path / "fig"),
         "--results", str(tmp_path / "res")],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert (tmp_path / "res" / "paper_trajectories.npz").stat().st_size > 0
    names = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert names == [
        "fig2_lag_free_cbf.png",
        "fig3_safe_sets.png",
        "fig4_trajectories.png",
        "fig5_paths.png",
    ]
    assert all((tmp_path / "fig" / n).stat().st_size > 20_000 for n in names)  # drawn, not blank


def test_record_writes_a_gif_with_one_strip_per_filter(tmp_path):
    imageio = __import__("pytest").importorskip("imageio.v2")
    out = tmp_path / "filters.gif"
    subprocess.run(
        [sys.executable, "scripts/record.py", "--seconds", "1", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, check=True,
    )  # fmt: skip
    frames = imageio.mimread(out)
    assert len(frames) == 21  # the initial frame and one per 0.05 s (half speed at 10 fps)
    assert frames[0].shape[:2] == (5 * 150, 600)  # no filter and the four filters, stacked
    # (tests/test_rendering.py checks what the strips show)
