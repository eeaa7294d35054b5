"""The scripts run end to end and write what they print."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lanekeep_env import compiled
from lanekeep_env.core.scenario import PAPER_STATES

ROOT = Path(__file__).resolve().parents[2]
needs_matplotlib = pytest.mark.skipif(
    importlib.util.find_spec("matplotlib") is None, reason="the plot extra is missing"
)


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


@pytest.mark.skipif(compiled.numba is None, reason="the fused cell needs the fast extra")
def test_the_vector_benchmark_measures_a_curve_where_its_cars_are(tmp_path):
    """On a curved road the vector envs are measured after 300 steps unless told otherwise:
    from the reset every car is on the straight lead-in (the 0.31x that was not a curve)."""
    out = tmp_path / "vector.json"
    subprocess.run(
        [
            sys.executable,
            "scripts/benchmark_vector.py",
            *("--road", "curve", "--num-envs", "20", "--steps", "2", "--rounds", "1"),
            *("--out", str(out)),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    record = json.loads(out.read_text())
    assert record["warmup"] == 300 and record["road"] == "curve"
    assert all(rate > 0 for rate in record["medians"].values())


@needs_matplotlib
def test_reproduce_paper_draws_every_figure_from_saved_results(tmp_path):
    subprocess.run(
        [
            sys.executable,
            "scripts/reproduce_paper.py",
            "--figures",
            str(tmp_path / "fig"),
            "--results",
            str(tmp_path / "res"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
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
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    frames = imageio.mimread(out)
    assert len(frames) == 21  # the initial frame and one per 0.05 s (half speed at 10 fps)
    assert frames[0].shape[:2] == (5 * 150, 600)  # no filter and the four filters, stacked
    # (tests/test_rendering.py checks what the strips show)


def ppo_experiments():
    """The helpers of scripts/ppo_experiments.py (pure), in the package."""
    from agents.figures import ppo_curves

    return ppo_curves


def fake_run(returns, violations_per_rollout, rollout=1024):
    """A run.json as agents.ppo.train writes it: episodes of 200 steps, cumulative counts."""
    steps = 200 * np.arange(1, len(returns) + 1)
    ends = rollout * np.arange(1, len(violations_per_rollout) + 1)
    return {
        "learning_curve": np.column_stack([steps, returns]).tolist(),
        "violations_curve": np.column_stack([ends, np.cumsum(violations_per_rollout)]).tolist(),
        "ppo": {"n_steps": rollout},
        "n_envs": 1,
    }


@needs_matplotlib
def test_ppo_experiments_never_writes_over_tracked_files_unless_told():
    for flag, path in (
        ("--figures", "docs/figures"),
        ("--results", "docs/results"),
        ("--runs", "agents/policies"),
    ):
        result = subprocess.run(
            [sys.executable, "scripts/ppo_experiments.py", flag, path],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 2 and "--regenerate-docs" in result.stderr


@needs_matplotlib
def test_ppo_curves_on_a_common_grid_and_plot_only_mode(tmp_path):
    module = ppo_experiments()
    timesteps = 60 * 200  # the last episode ends there; the last rollout ends before
    runs = {  # two seeds per filter: returns rising, violations per rollout falling (none)
        "none": [fake_run(np.arange(60.0) + s, np.arange(10, 0, -1) * 100 + s) for s in (0, 2)],
        "lccbf": [fake_run(np.full(60, 150.0 + s), np.zeros(10)) for s in (0, 2)],
    }
    curves = module.curves(list(runs.values()), tuple(runs), timesteps)
    assert len(curves["grid"]) == module.GRID_POINTS and curves["grid"][-1] == timesteps
    assert curves["cost"]["lccbf"]["mean"] == [0.0] * module.GRID_POINTS
    none = curves["cost"]["none"]
    assert none["mean"][0] == 1001 and none["mean"][-1] == 101 and none["std"][0] == 1
    assert curves["return"]["none"]["mean"][-1] == pytest.approx(55.5)  # last 10 of 0..59, +1
    assert curves["return"]["lccbf"]["std"][0] == pytest.approx(1.0)
    report = tmp_path / "report.json"
    report.write_text(json.dumps({"seeds": [0, 2], "curves": curves}))
    subprocess.run(
        [
            sys.executable,
            "scripts/ppo_experiments.py",
            "--plot-only",
            str(report),
            "--results",
            str(tmp_path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert (tmp_path / "ppo_learning_curves.png").stat().st_size > 20_000
    drawn = module.plot_curves(json.loads(report.read_text()), tmp_path / "again.png")
    assert "[" not in drawn["title"] and "seeds 0, 2" in drawn["title"]
    assert drawn["panels"][0].startswith("episode return")
    assert drawn["panels"][1].startswith("violating steps per rollout")
    assert drawn["cost"] == curves["cost"] and drawn["return"] == curves["return"]


def test_record_writes_an_mp4_through_the_render_extras_ffmpeg(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "filters.mp4"
    subprocess.run(
        [sys.executable, "scripts/record.py", "--seconds", "0.5", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_curved_roads_measures_each_filter_and_refuses_a_radius_too_sharp(tmp_path):
    out = tmp_path / "curved.json"
    result = subprocess.run(
        [
            sys.executable,
            "scripts/curved_roads.py",
            "--episodes",
            "40",
            "--roads",
            "curve",
            "--periods",
            "0.05",
            "--radii",
            "50",
            "8",
            "--filters",
            "none",
            "lccbf",
            "lccbf:curvature",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "violation rates on curved roads" in result.stdout
    rows = json.loads(out.read_text())["rows"]
    by_key = {(r["radius"], r["filter"], r["feedforward"], r["controller"]): r for r in rows}
    assert by_key[(None, "none", None, "adversarial")]["violations"] == 40
    assert by_key[(None, "lccbf", "full", "adversarial")]["violations"] == 0
    assert by_key[(50.0, "lccbf", "full", "linear")]["episodes"] == 40
    assert "no longer holds the car" in by_key[(8.0, "lccbf", "full", "linear")]["refused"]
    assert (None, "none", None, "linear") in by_key and (50.0, "none", None, "linear") not in by_key


@pytest.mark.parametrize(
    ("script", "argument", "message"),
    [
        ("curved_roads.py", ["--episodes", "6"], "multiple of 4"),
        ("curved_roads.py", ["--radii", "0"], "--radii"),
        ("curved_roads.py", ["--periods", "0"], "dt="),
        ("curved_roads.py", ["--filters", "lccbf:ful"], "feedforward"),
        ("robustness.py", ["--episodes", "6"], "multiple of 4"),
        ("robustness.py", ["--margins", "0.9"], "--margins=0.9"),
        ("robustness.py", ["--axes", "wind"], "invalid choice"),
        ("gusts.py", ["--episodes", "6"], "multiple of 4"),
        ("gusts.py", ["--bound", "0"], "--bound=0.0: must lie in"),
        ("gusts.py", ["--dt", "0.01", "--spacing", "0.02"], "--spacing=0.02"),
        ("gusts.py", ["--channel", "wind"], "invalid choice"),
        ("rate_limit.py", ["--rate", "0"], "--rate=0.0: must lie in"),
        ("rate_limit.py", ["--states", "0"], "--states=0"),
        ("rate_limit.py", ["--duration", "-1"], "--duration=-1.0"),
        ("rate_limit.py", ["--spacing", "1e-9"], "the instants a hold"),
        ("gusts.py", ["--spacing", "1e-9"], "the instants a hold"),
        ("every_instant.py", ["--spacing", "1e-9"], "the instants a hold"),
        ("every_instant.py", ["--dt", "0"], "dt=0.0"),
        ("tyre_every_instant.py", ["--spacing", "1e-9"], "the instants a hold"),
        ("tyre_every_instant.py", ["--bound", "-1"], "--bound=-1.0"),
        ("tyre_every_instant.py", ["--V", "0"], "V=0.0"),
        ("issf.py", ["--epsilon", "0"], "issf_epsilon=0.0"),
        ("issf.py", ["--lam", "-1"], "issf_lambda=-1.0"),
        ("issf.py", ["--episodes", "6"], "multiple of 4"),
        ("remedies.py", ["--episodes", "6"], "multiple of 4"),
        ("remedies.py", ["--axes", "lag"], "invalid choice"),
        ("preview.py", ["--preview", "0"], "--preview=0.0: must lie in"),
        ("preview.py", ["--states", "0"], "--states=0"),
        ("preview.py", ["--spacing", "1e-9"], "the instants a hold"),
    ],
)
def test_the_map_scripts_check_their_arguments_before_any_work(tmp_path, script, argument, message):
    result = subprocess.run(
        [sys.executable, f"scripts/{script}", *argument, "--out", str(tmp_path / "x.json")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and message in result.stderr
    assert not (tmp_path / "x.json").exists()


@needs_matplotlib
def test_curved_figure_draws_from_its_saved_runs(tmp_path):
    out, figure = tmp_path / "paths", tmp_path / "curved.png"
    command = [
        sys.executable,
        "scripts/curved_figure.py",
        "--seconds",
        "3",
        "--out",
        str(out),
        "--figure",
        str(figure),
    ]
    subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)
    runs = json.loads(out.with_name("paths.json").read_text())["runs"]
    assert set(runs) == {
        "no filter",
        "CBF (lag-free)",
        "LCCBF, l kappa + xi l dkappa/dt",
        "LCCBF, l kappa only",
    }
    assert min(runs["no filter"]["margin"]) < 0  # the nominal command leaves the lane
    assert min(runs["LCCBF, l kappa + xi l dkappa/dt"]["margin"]) > 0
    assert min(runs["LCCBF, l kappa + xi l dkappa/dt"]["h"]) > -1e-6
    assert len(runs["LCCBF, l kappa only"]["boxes"]) == 3  # one a second
    drawn = figure.read_bytes()
    subprocess.run([*command, "--plot-only"], cwd=ROOT, check=True, capture_output=True)
    assert figure.read_bytes() == drawn  # drawn from the file, the same bytes


def test_robustness_maps_an_axis_searches_the_margin_and_prints_markdown(tmp_path):
    out = tmp_path / "map.json"
    command = [
        sys.executable,
        "scripts/robustness.py",
        "--episodes",
        "40",
        "--axes",
        "rate",
        "--filters",
        "none",
        "lccbf",
        "--margins",
        "0.3",
        "0.05",
        "--out",
        str(out),
    ]
    subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)
    rows = json.loads(out.read_text())["rows"]
    assert {r["label"] for r in rows} == {"2 rad/s", "1 rad/s", "0.5 rad/s"}
    key = {(r["label"], r["filter"], r["margin"], r["group"]): r for r in rows}
    assert key[("2 rad/s", "none", 0.0, "linear")]["episodes"] == 40
    assert key[("0.5 rad/s", "lccbf", 0.0, "linear")]["violations"] > 0  # the limit binds
    tried = sorted({r["margin"] for r in rows if r["label"] == "0.5 rad/s"})
    assert tried[:2] == [0.0, 0.05]  # margins in increasing order, from the smallest
    assert not any(r["margin"] for r in rows if r["label"] == "2 rad/s")  # nothing to restore
    table = subprocess.run(
        [sys.executable, "scripts/robustness.py", "--markdown", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "| rate | 0.5 rad/s |" in table and "LCCBF margin (m) for 0" in table


@needs_matplotlib
def test_robustness_figure_draws_the_saved_map_byte_for_byte(tmp_path):
    figure = tmp_path / "map.png"
    command = [
        sys.executable,
        "scripts/robustness_figure.py",
        "--results",
        "docs/results/robustness.json",
        "--remedies",
        "docs/results/remedies.json",
        "--figure",
        str(figure),
    ]
    subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)
    assert figure.read_bytes() == (ROOT / "docs/figures/robustness.png").read_bytes()


def test_the_saved_map_covers_every_axis_and_filter_and_lccbf_is_safe_on_its_model():
    record = json.loads((ROOT / "docs/results/robustness.json").read_text())
    rows = [r for r in record["rows"] if "refused" not in r]
    assert record["episodes"] == 10_000
    assert {r["axis"] for r in rows} == {"lag", "speed", "dynamic", "rate", "disturbance", "noise"}
    assert {r["filter"] for r in rows} == {"none", "cbf", "lccbf", "bscbf", "hocbf"}
    nominal = [r for r in rows if (r["axis"], r["label"], r["filter"]) == ("lag", "1x", "lccbf")]
    assert len(nominal) == 2 and all(r["violations"] == 0 for r in nominal)  # Theorem 2
    assert all(r["violations"] > 0 for r in rows if r["filter"] == "none")


@pytest.mark.parametrize(
    ("argument", "message"),
    [
        (["--out", "/proc/no/such.json"], "cannot write there"),
        (["--markdown", "no/such.json"], "no such file"),
    ],
)
def test_robustness_checks_its_paths_before_any_work(argument, message):
    result = subprocess.run(
        [sys.executable, "scripts/robustness.py", *argument],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and message in result.stderr


@needs_matplotlib
def test_safe_rl_figure_groups_seeds_into_variants(tmp_path):
    from agents.figures import safe_rl as safe_rl_figure

    def row(filt, seed, steps, rate, **extra):
        variant = f"{filt}{extra}"  # what agents.sweep names everything but the seed
        return {
            "variant": variant,
            "task": "track",
            "filter": filt,
            "seed": seed,
            "xi": 0.3,
            "timesteps": 100,
            "cost_limit": None,
            "intervention_penalty": 0.0,
            "corrected_actions": False,
            "train_violation_steps": steps,
            "none_violation_rate": rate,
            "lccbf_violation_rate": 0.0,
            **extra,
        }

    rows = [
        row("none", 0, 100, 0.9),
        row("none", 1, 300, 0.7),
        row("none", 0, 10, 0.2, cost_limit=5.0),
        row("lccbf", 0, 0, 1.0, intervention_penalty=1.0, corrected_actions=True),
        row("lccbf", 0, 0, 0.5, xi=0.0),
    ]
    groups = safe_rl_figure.variants(rows)
    assert list(groups) == [
        "LCCBF-PPO, xi = 0",
        "PPO",
        "PPO-Lagrangian (shaped), d = 5",
        "LCCBF-PPO, c = 1, corrected actions",
    ]
    table = safe_rl_figure.markdown(groups, "lccbf").splitlines()
    assert table[3].startswith("| PPO | 2 | 200 ± 100 |")
    assert "| 0.800 ± 0.100 |" in table[3]  # the rate without a filter, over both seeds
    assert table[4].startswith("| PPO-Lagrangian (shaped), d = 5 | 1 | 10 ± 0 |")
    results = tmp_path / "results.json"
    results.write_text(json.dumps(rows))
    figure = tmp_path / "f.png"
    drawn = subprocess.run(
        [
            sys.executable,
            "scripts/safe_rl_figure.py",
            "--results",
            str(results),
            "--figure",
            str(figure),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert drawn.stdout.splitlines()[: len(table)] == table
    assert figure.stat().st_size > 10_000
    # Budgets are told apart; seeds evaluated on other episode counts are refused.
    longer = {**rows[0], "timesteps": 2, "seed": 5}
    assert "PPO, 2 steps" in safe_rl_figure.variants(
        [{**r, "timesteps": 1} for r in rows] + [longer]
    )
    mixed = [{**rows[0], "none_episodes": 10}, {**rows[1], "none_episodes": 20}]
    with pytest.raises(ValueError, match="evaluated on different episode counts"):
        safe_rl_figure.variants(mixed)
    for bad in ([], {}, [{"name": "x"}]):
        with pytest.raises(ValueError, match=r"not a sweep's results\.json"):
            safe_rl_figure.variants(bad)


def test_benchmark_reset_reports_resets_per_second(tmp_path):
    out = tmp_path / "reset.json"
    subprocess.run(
        [
            sys.executable,
            "scripts/benchmark_reset.py",
            "--resets",
            "2",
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
    medians = json.loads(out.read_text())["medians"]
    assert set(medians) == {
        "CartPole-v1",
        *(f"LaneKeepLagRoad-v0, time_limit={t:g}" for t in (10, 1e3, 9e4)),
    }
    assert all(rate > 0 for rate in medians.values())


def script_module(name: str):
    spec = importlib.util.spec_from_file_location(f"script_{name}", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@needs_matplotlib
@pytest.mark.parametrize(
    ("script", "argv"),
    [
        ("reproduce_paper", []),
        ("record", []),
        ("record", ["--road", "curve"]),
        ("curved_figure", []),
        ("robustness_figure", []),
        ("safe_rl_figure", []),
        ("ppo_experiments", []),
        ("gusts", []),
        ("every_instant", []),
        ("tyre_every_instant", []),
        ("rate_limit", []),
        ("rate_limit_figure", []),
        ("issf", []),
        ("remedies", []),
        ("preview", []),
    ],
)
def test_no_script_writes_into_docs_unless_told(script, argv):
    pytest.importorskip("imageio")
    args = script_module(script).parse_args(argv)
    outputs = {k: v for k, v in vars(args).items() if k in ("out", "figure", "figures")}
    assert outputs, f"{script} names no output"
    for name, value in outputs.items():
        assert Path(value).parts[0] == "results", f"{script} --{name} defaults to {value}"


@needs_matplotlib
def test_rate_limit_measures_both_filters_and_the_figure_draws_the_served_states(tmp_path):
    out, figure = tmp_path / "rate.json", tmp_path / "rate.png"
    argv = ["--rate", "0.5", "--states", "30", "--duration", "2", "--out", str(out)]
    subprocess.run([sys.executable, "scripts/rate_limit.py", *argv], cwd=ROOT, check=True)
    record = json.loads(out.read_text())
    rows = {r["filter"]: r for r in record["rows"]}
    invariant = "rate-invariant LCCBF, from its set"
    assert set(rows) == {"LCCBF", "rate-aware LCCBF", invariant} and len(record["starts"]) == 30
    aware = rows["rate-aware LCCBF"]
    assert aware["episodes"] == 150 and aware["out_clean"] == 0 and aware["singular"] > 0
    assert aware["served"] == np.mean(aware["served_mask"]) < rows["LCCBF"]["served"] + 1e-12
    kept = rows[invariant]  # from its own set: the theorem's figures
    assert kept["episodes"] == 150 and kept["out"] == 0 and kept["singular"] == 0
    assert kept["min_in_set"] >= 0.0 and kept["served"] == 1.0 and 0.0 <= kept["set_share"] < 0.2
    drawn = ["--results", str(out), "--figure", str(figure)]
    subprocess.run([sys.executable, "scripts/rate_limit_figure.py", *drawn], cwd=ROOT, check=True)
    assert figure.stat().st_size > 10_000


def test_issf_measures_each_setting_beside_its_theorems_floor(tmp_path):
    out = tmp_path / "issf.json"
    argv = ["--epsilon", "0.1", "--lam", "0", "--bound", "0.2", "--episodes", "8"]
    subprocess.run(
        [sys.executable, "scripts/issf.py", *argv, "--out", str(out)], cwd=ROOT, check=True
    )
    rows = json.loads(out.read_text())["rows"]
    assert [r["group"] for r in rows] == ["linear", "adversarial"]
    assert all(r["floor"] == pytest.approx(-0.1 * 0.2**2 / 4) and r["episodes"] == 8 for r in rows)


def test_preview_measures_todays_filter_beside_the_previewing_one(tmp_path):
    out = tmp_path / "preview.json"
    argv = ["--dt", "0.05", "--preview", "0.3", "--states", "20", "--duration", "2"]
    subprocess.run(
        [sys.executable, "scripts/preview.py", *argv, "--out", str(out)], cwd=ROOT, check=True
    )
    rows = json.loads(out.read_text())["rows"]
    assert [(r["start"], r["filter"], r["preview"], r["instants"]) for r in rows] == [
        (start, *filt) for start in ("origin", "random") for filt in TODAY_AND_PREVIEW
    ]
    for row in rows[1::2]:
        assert row["states"] == 20 and row["singular"] == 0
        assert row["min_h"] >= 0.0 and row["min_b_p"] >= 0.0
    assert rows[0]["min_b_p"] is None


TODAY_AND_PREVIEW = [("today", None, None), ("every instant", 0.3, 25)]


@pytest.mark.skipif(compiled.numba is None, reason="the fused path needs the fast extra")
def test_benchmark_remedies_times_each_remedy_on_both_paths(tmp_path):
    out = tmp_path / "remedies.json"
    command = ["scripts/benchmark_remedies.py", "--episodes", "4", "--rounds", "1"]
    subprocess.run(
        [sys.executable, *command, "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    medians = json.loads(out.read_text())["medians"]
    assert len(medians) == 1 + 5 * 2  # the baseline, and five remedies on two paths
    assert {"LCCBF, one step, fused", "ISSf, gusts 0.2 m/s, numpy"} <= set(medians)
    assert all(rate > 0 for rate in medians.values())


def test_tyre_every_instant_keeps_both_barriers_while_feasible_where_one_step_dips(tmp_path):
    out = tmp_path / "tyre.json"
    argv = ["--dt", "0.1", "--states", "20", "--duration", "1", "--out", str(out)]
    subprocess.run([sys.executable, "scripts/tyre_every_instant.py", *argv], cwd=ROOT, check=True)
    record = json.loads(out.read_text())
    rows = {(r["filter"], r["bound"], r["rate"]): r for r in record["rows"]}
    assert set(rows) == {
        ("one step", 0.0, None),
        ("every instant", 0.0, None),
        ("every instant", 0.2, None),
        ("every instant", 0.0, 1.0),
    }
    assert rows[("one step", 0.0, None)]["min_b"] < 0.0  # it dips inside the hold
    for key, row in rows.items():
        assert row["states"] == 20 and 0.0 <= row["active"] <= 1.0
        if key[0] == "every instant":
            assert row["min_h_feasible"] >= -1e-9 and row["min_b_feasible"] >= -1e-9
            assert row["feasible_episodes"] > 0.5
