"""The tyre-model scripts run end to end, write what they print and refuse bad input."""

import importlib.util
import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

from agents.experiments import tyre_tables
from agents.experiments.tyre_filters import MARGINS, MISMATCHES
from agents.experiments.tyre_remedies import REMEDIES, REMEDY_AXES
from lanekeep_env.model import tyre_lane

ROOT = Path(__file__).resolve().parents[2]
needs_matplotlib = pytest.mark.skipif(
    importlib.util.find_spec("matplotlib") is None, reason="the plot extra is missing"
)
SET_NAMES = {"S~", "S_lc ∩ S~", "(3) S_lc ∩ S~", "corners"}
COST_HEADER = "| dt (s) | V (m/s) | controller | car and LCCBF | episodes | out |"


def run_script(*argv, check=True):
    return subprocess.run(
        [sys.executable, *map(str, argv)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=check,
    )


@pytest.fixture(scope="module")
def cost_record(tmp_path_factory):
    """The `cost` and `sets` parts at 8 episodes and dt = 0.05 s: (path, record, stdout)."""
    out = tmp_path_factory.mktemp("tyre") / "x.json"
    result = run_script(
        "scripts/tyre_filters.py",
        *("--episodes", 8, "--dt", 0.05, "--parts", "cost", "sets", "--out", out),
    )
    return out, json.loads(out.read_text()), result.stdout


def test_tyre_filters_costs_both_lccbfs_from_the_same_starts(cost_record):
    _, record, stdout = cost_record
    rows = record["rows"]
    assert record["episodes"] == 8 and {r["part"] for r in rows} == {"cost"}
    by_key = {(r["V"], r["controller"], r["filter_model"]): r for r in rows}
    assert len(rows) == len(by_key) == 12
    assert set(by_key) == set(
        itertools.product((10.0, 20.0, 30.0), ("linear", "random"), ("linear", "dynamic"))
    )
    assert all(r["filter"] == "lccbf" and r["dt"] == 0.05 for r in rows)
    for (V, controller, model), row in by_key.items():
        if model == "linear":  # model (3)'s LCCBF on the kinematic car
            assert row["model"] == "linear" and row["tyres"] is None
            continue
        kinematic = by_key[(V, controller, "linear")]
        assert row["model"] == "dynamic" and row["tyres"] == "dry"
        assert 1 <= row["episodes"] == kinematic["episodes"] <= 8  # the same starts
        assert row["violations"] == 0  # the tyre-model LCCBF holds its own car
    assert COST_HEADER in stdout


def test_tyre_filters_workers_give_each_period_the_rows_one_process_gives(cost_record, tmp_path):
    out = tmp_path / "two.json"
    run_script(
        "scripts/tyre_filters.py",
        *("--episodes", 8, "--dt", 0.1, 0.05, "--parts", "cost", "--workers", 2, "--out", out),
    )
    rows = json.loads(out.read_text())["rows"]
    assert [r["dt"] for r in rows] == [0.1] * 12 + [0.05] * 12  # in the order of --dt
    assert rows[12:] == cost_record[1]["rows"]


def test_tyre_filters_sections_keep_the_tyre_set_inside_its_lane_cbf_and_the_corners(
    cost_record,
):
    sets = cost_record[1]["sets"]
    assert (sets["V"], sets["tyres"], sets["steering"]) == (20.0, "dry", [-0.1, 0.0, 0.1])
    assert len(sets["y"]) == len(sets["psi"]) == 121
    masks = sets["masks"]
    assert set(masks) == SET_NAMES
    for sections in masks.values():
        assert len(sections) == 3
        for section in sections:
            assert len(section) == 121
            assert all(len(row) == 121 and set(row) <= {"0", "1"} for row in section)
    for k in range(3):
        inside = {
            (i, j)
            for i, row in enumerate(masks["S_lc ∩ S~"][k])
            for j, c in enumerate(row)
            if c == "1"
        }
        assert inside  # not empty at any steering
        for name in ("S~", "corners"):
            assert all(masks[name][k][i][j] == "1" for i, j in inside), (name, k)


def test_tyre_filters_markdown_prints_the_saved_cost_table(cost_record):
    out, record, _ = cost_record
    table = run_script("scripts/tyre_filters.py", "--markdown", out).stdout
    assert COST_HEADER in table
    assert sum(line.startswith("| 0.05 |") for line in table.splitlines()) == len(record["rows"])


def test_tyre_filters_mismatch_searches_the_margins_in_order(tmp_path):
    out = tmp_path / "mismatch.json"
    run_script(
        "scripts/tyre_filters.py",
        *("--episodes", 4, "--dt", 0.05, "--parts", "mismatch", "--out", out),
    )
    record = json.loads(out.read_text())
    refused = [r for r in record["rows"] if "refused" in r]  # a margin leaving no set
    rows = [r for r in record["rows"] if "refused" not in r]
    assert all(
        "room the lane leaves" in r["refused"] or "lies in it" in r["refused"] for r in refused
    )
    assert record["sets"] is None
    assert {r["part"] for r in rows} == {"mismatch"}
    assert {r["label"] for r in rows} == set(MISMATCHES)
    assert all(r["filter"] == "lccbf" and r["filter_model"] == "dynamic" for r in rows)
    assert all(r["episodes"] == 4 and r["dt"] == 0.05 for r in rows)
    for label in MISMATCHES:
        at = [r for r in rows if r["label"] == label]
        tried = list(dict.fromkeys(r["margin"] for r in at))
        assert tried == [0.0, *MARGINS][: len(tried)]  # from no margin up, in order
        for margin in tried:
            groups = [r for r in at if r["margin"] == margin]
            assert sorted(r["group"] for r in groups) == ["adversarial", "linear"]
            clean = all(r["violations"] == 0 for r in groups)
            if margin != tried[-1]:
                assert not clean  # the search goes on only while a group leaves the lane
            elif margin != MARGINS[-1] and not any(r["label"] == label for r in refused):
                assert clean  # and stops at the first margin that holds both
    table = run_script("scripts/tyre_filters.py", "--markdown", out).stdout
    assert "| dt (s) | design and car | out, no margin | margin for 0 (m) |" in table
    assert COST_HEADER not in table


@needs_matplotlib
def test_tyre_figure_draws_the_sets_and_the_map_only_with_dynamic_rows(cost_record, tmp_path):
    sets, drawn_map = tmp_path / "a.png", tmp_path / "b.png"
    result = run_script(
        "scripts/tyre_filters_figure.py",
        *("--results", cost_record[0], "--sets", sets, "--map", drawn_map),
    )
    assert sets.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and sets.stat().st_size > 20_000
    assert not drawn_map.exists()  # no dynamic rows, no map
    assert result.stdout.split() == ["wrote", str(sets)]

    dynamic = [
        {
            "part": "dynamic",
            "group": group,
            "dt": dt,
            "V": V,
            "tyres": tyres,
            "filter": barrier,
            "filter_model": model,
            "episodes": 8,
            "violations": k % 5,
        }
        for k, (dt, V, tyres, (barrier, model), group) in enumerate(
            itertools.product(
                (0.01, 0.05),
                (10.0, 20.0),
                ("dry", "wet"),
                [("cbf", "linear"), ("lccbf", "linear"), ("lccbf", "dynamic")],
                ("linear", "adversarial"),
            )
        )
    ]
    results = tmp_path / "dynamic.json"
    results.write_text(json.dumps({"episodes": 8, "rows": dynamic, "sets": None}))
    sets.unlink()
    run_script(
        "scripts/tyre_filters_figure.py",
        *("--results", results, "--sets", sets, "--map", drawn_map),
    )
    assert drawn_map.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and not sets.exists()


def test_tyre_weights_runs_and_reports_its_best_weights(tmp_path):
    out = tmp_path / "weights.json"
    result = run_script("scripts/tyre_weights.py", "--samples", 2000, "--out", out)
    record = json.loads(out.read_text())
    best = record["best"]
    assert record["samples"] == 2000 and len(record["cars"]) == 6
    assert len(best["weights"]) == 4 and best["weights"][0] == 1.0 and best["rho"] > 0
    assert len(best["ratios"]) == 6
    assert min(best["ratios"]) == max(min(r["ratios"]) for r in record["rows"][1:])
    assert "best at its worst car" in result.stdout


def test_the_saved_weights_record_gives_the_tyre_lane_weights():
    record = json.loads((ROOT / "docs/results/tyre_weights.json").read_text())
    best, first = record["best"], record["rows"][0]
    assert record["samples"] == 40_000
    assert best["weights"] == list(tyre_lane.LANE_WEIGHTS)
    assert best["rho"] == tyre_lane.STEER_WEIGHT
    assert best in record["rows"][1:]
    assert min(best["ratios"]) == max(min(r["ratios"]) for r in record["rows"][1:])
    assert first["weights"][2:] == [0.0, 0.0]  # on y_R and psi alone
    assert max(first["ratios"]) < min(best["ratios"])


@pytest.mark.parametrize(
    ("script", "argument", "message"),
    [
        ("tyre_filters.py", ["--episodes", "6"], "--episodes 6: must be a positive multiple"),
        ("tyre_filters.py", ["--dt", "2"], "--dt=2.0: must lie in"),
        ("tyre_filters.py", ["--workers", "0"], "--workers=0: must be"),
        ("tyre_filters.py", ["--out", "/proc/no/such.json"], "--out '/proc/no/such.json'"),
        ("tyre_filters.py", ["--markdown", "no/such.json"], "--markdown no/such.json"),
        ("tyre_weights.py", ["--samples", "10"], "--samples 10: must be >= 1000"),
    ],
)
def test_the_tyre_scripts_refuse_bad_input_before_any_work(tmp_path, script, argument, message):
    out = tmp_path / "x.json"
    argv = argument if "--out" in argument else [*argument, "--out", out]
    result = run_script(f"scripts/{script}", *argv, check=False)
    assert result.returncode == 2 and message in result.stderr
    assert "usage:" in result.stderr and not result.stdout
    assert not out.exists()


def test_the_saved_record_covers_every_cell_and_the_tyre_filters_hold_their_car():
    record = json.loads((ROOT / "docs/results/tyre_filters.json").read_text())
    rows = [r for r in record["rows"] if "refused" not in r]
    assert record["episodes"] == 10_000
    dynamic = [r for r in rows if r["part"] == "dynamic"]
    cells = {(r["dt"], r["V"], r["tyres"], r["filter"], r["filter_model"]) for r in dynamic}
    assert len(cells) == 2 * 6 * 6 and len(dynamic) == 2 * len(cells)  # two groups a cell
    own = [r for r in dynamic if r["filter_model"] == "dynamic"]
    assert all(r["violations"] == 0 and r["episodes"] == 10_000 for r in own)
    assert all(r["min_barrier"] >= -1e-9 for r in own if r["filter"] == "lccbf")
    assert any(r["violations"] for r in dynamic if r["filter_model"] == "linear")
    assert {r["label"] for r in rows if r["part"] == "mismatch"} == set(MISMATCHES)


@needs_matplotlib
def test_the_tyre_figures_are_drawn_from_the_saved_record_byte_for_byte(tmp_path):
    sets, drawn_map = tmp_path / "sets.png", tmp_path / "map.png"
    run_script(
        "scripts/tyre_filters_figure.py",
        *("--results", "docs/results/tyre_filters.json", "--sets", sets, "--map", drawn_map),
    )
    assert sets.read_bytes() == (ROOT / "docs/figures/tyre_sets.png").read_bytes()
    assert drawn_map.read_bytes() == (ROOT / "docs/figures/tyre_map.png").read_bytes()


@needs_matplotlib
@pytest.mark.parametrize(
    ("content", "message"),
    [("not json", "Expecting value"), ('{"rows": [{"x": 1}]}', "not a record"), ("{}", "not a")],
)
def test_the_tyre_figure_refuses_what_is_not_a_record(tmp_path, content, message):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    result = subprocess.run(
        [sys.executable, "scripts/tyre_filters_figure.py", "--results", str(bad)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode != 0 and message in result.stderr
    assert "Traceback" not in result.stderr


def test_tyre_filters_every_instant_rows_keep_every_episode_in(tmp_path):
    out = tmp_path / "every.json"
    run_script(
        "scripts/tyre_filters.py",
        *("--episodes", 8, "--dt", 0.05, "--parts", "every_instant", "--out", out),
    )
    rows = json.loads(out.read_text())["rows"]
    assert len(rows) == 6 * 2  # every setting of the dynamic axis, both groups
    assert all(r["part"] == "dynamic" and r["instants"] == 25 for r in rows)
    assert all(r["violations"] == 0 and r["min_barrier"] >= 0.0 for r in rows)
    table = run_script("scripts/tyre_filters.py", "--markdown", out).stdout
    assert "| LCCBF (tyres, every instant) | min barrier, LCCBF (tyres, every instant)" in table


def test_the_saved_remedies_record_covers_every_cell_and_the_docs_print_its_tables():
    record = json.loads((ROOT / "docs/results/tyre_remedies.json").read_text())
    rows = [r for r in record["rows"] if "refused" not in r]
    refused = [r for r in record["rows"] if "refused" in r]
    assert record["episodes"] == 10_000 and all(r["episodes"] == 10_000 for r in rows)
    # the bound-given filter at 1 m/s, and with it its robust set: its buffer leaves no state
    assert sorted((r["dt"], r["disturbance"], r["remedy"], r["robust_set"]) for r in refused) == [
        (dt, 1.0, name, robust)
        for dt in (0.01, 0.05)
        for name, robust in (("bound given", False), ("bound given", True), ("today", True))
    ]
    assert all("buffer c_D" in r["refused"] for r in refused)
    expected = {
        (dt, axis, tuple(setting.values()), name, robust, group)
        for dt in (0.01, 0.05)
        for axis, settings in REMEDY_AXES.items()
        for setting in settings
        for name, _, robust in REMEDIES[axis]
        for group in ("linear", "adversarial")
        if not ((robust or name == "bound given") and setting == {"disturbance": 1.0})
    }
    keys = {axis: list(settings[0]) for axis, settings in REMEDY_AXES.items()}
    found = {
        (
            r["dt"],
            r["axis"],
            tuple(r[k] for k in keys[r["axis"]]),
            r["remedy"],
            r["robust_set"],
            r["group"],
        )
        for r in rows
    }
    assert found == expected and len(rows) == len(expected)
    for row in rows:  # what the every-instant theorem covers, on the filter's own car
        if row["remedy"] in ("bound given", "rate-aware"):
            assert row["min_barrier_feasible"] >= 0.0
        if row["remedy"] == "bound given" and row["robust_set"]:  # and the buffer's floor
            assert row["min_barrier_feasible"] >= row["start_floor"] > 0.0
    docs = (ROOT / "docs/linear_plants.md").read_text()
    for table in tyre_tables.markdown(record).split("\n\n")[1:]:
        assert table in docs
