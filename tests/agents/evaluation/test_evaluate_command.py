"""``scripts/evaluate.py`` names what a cell takes: ``--controllers module:Class``,
``--road-file``, ``--param``; bad input is one line before any work; the table is narrow."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from agents import evaluation
from agents.evaluation.table import TABLE
from agents.experiments import evaluate
from lanekeep_env import compiled
from lanekeep_env.road import to_json
from tests.agents.evaluation.test_cell_inputs import BEND, EXAMPLES

ROOT = Path(__file__).resolve().parents[3]
QUICK = ["--episodes", "6", "--dt", "0.05", "--path", "numpy"]


def run(argv, capsys):
    """The command in this process: its rows and what it printed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rows = evaluate.main(*evaluate.parse_args(argv))
    return rows, capsys.readouterr().out


def refused(argv, capsys):
    """The last line of the command's error, which it exits with (2) before any work."""
    with pytest.raises(SystemExit) as exit_:
        evaluate.parse_args(argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_a_default_runs_table_is_narrow_and_shows_the_results(tmp_path, capsys):
    argv = ["--filters", "none", "lccbf", "--episodes", "4", "--path", "numpy"]  # else default
    rows, out = run([*argv, "--out", str(tmp_path / "a")], capsys)
    table = [line for line in out.splitlines() if "┃" in line or "│" in line]
    assert max(len(line) for line in table) < 150
    for title in ("filter", "viol", "rate", "95% CI", "min h", "track err"):
        assert title in table[0]
    for title in ("tyres", "noise", "randomize", "xi_f", "l_f"):
        assert f" {title} " not in table[0]
    written = json.loads((tmp_path / "a.json").read_text())
    assert {key for _, key, _ in TABLE} - {"ci"} <= set(written[0])  # the files keep them all
    assert len(written) == len(rows) == 2


def test_a_setting_off_its_default_is_shown(tmp_path, capsys):
    _, out = run(
        [*QUICK, "--filters", "lccbf", "--xi", "0.5", "--out", str(tmp_path / "b")], capsys
    )
    header = next(line for line in out.splitlines() if "┃" in line)
    assert " xi " in header and " dt " in header and " xi_f " not in header


def test_the_command_names_a_class_a_road_file_and_the_cars_parameters(tmp_path, capsys):
    (tmp_path / "bend.json").write_text(json.dumps(to_json(BEND)))
    argv = [*QUICK, "--filters", "none", "lccbf", "--controllers", f"{EXAMPLES}:HalfLock"]
    argv += ["--road-file", str(tmp_path / "bend.json"), "--param", "l=2.7,3.0"]
    argv += ["--param", "w=1.7", "--out", str(tmp_path / "c")]
    rows, out = run(argv, capsys)
    assert [(r["filter"], r["l"], r["w"]) for r in rows] == [
        ("none", 2.7, 1.7),
        ("none", 3.0, 1.7),
        ("lccbf", 2.7, 1.7),
        ("lccbf", 3.0, 1.7),
    ]
    written = json.loads((tmp_path / "c.json").read_text())
    assert {r["controller"] for r in written} == {f"{EXAMPLES}:HalfLock"}
    assert all(r["road"] == "bend" and r["road_json"] == to_json(BEND) for r in written)
    header = next(line for line in out.splitlines() if "┃" in line)
    assert " road " in header and " l " in header and "HalfLock" in out


FUSED_5 = ["--instants", "5", "--path", "fused"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--param", "ll=3"], "'ll' is no car parameter of the env; did you mean 'l'?"),
        (["--param", "xi=0.2"], "has --xi of its own"),
        (["--param", "l=abc"], "must be name=value"),
        (["--param", "l_f=3.0"], "l_f=3.0: must be < l=2.7"),
        (["--param", "l=2.5", "--param", "l=3"], "given twice"),
        (["--controllers", "no_such_module:Thing"], "no module named 'no_such_module'"),
        (["--controllers", f"{EXAMPLES}:NoPredict"], "has no predict"),
        (["--road-file", "no/such/road.json"], "cannot read it"),
        (["--road-file", "tests/agents/evaluation/controller_examples.py"], "line 1: "),
        (["--road", "curve", "--road-file", "BEND", "--radius", "50"], None),
        (["--road-file", "BEND", "--radius", "50"], "only a named curve has a radius"),
        (["--disturbance-bound", "big", "--instants", "5"], "'big' is neither a bound"),
        (["--disturbance-bound", "0.2", "--filters", "lccbf"], "needs instants="),
        (["--instants", "5", "--filters", "none"], "are a filter's: add one to --filters"),
        (["--filter-steer-rate-max", "1", "--filters", "lccbf"], "needs instants="),
        (["--filter-steer-rate-max", "x", "--instants", "5"], "'x' is neither a bound"),
        (["--disturbance-bound", "same", "--instants", "5"], "a cell has no --disturbance"),
        (["--filter-steer-rate-max", "same", "--instants", "5"], "no --steer-rate-max"),
        (["--issf-epsilon", "0.1", "--filters", "lccbf"], "issf_epsilon=0.1 needs instants="),
        (["--issf-epsilon", "0", "--instants", "5"], "issf_epsilon=0.0: must lie in"),
        (["--filters", "lccbf", *FUSED_5], None),
        (
            ["--model", "dynamic", "--filter-model", "dynamic", "--filters", "lccbf", *FUSED_5],
            "an every-instant filter of the tyre model, or with a preview, runs in numpy",
        ),
        (["--preview", "0.3", "--instants", "5"], "--preview 0.3: a straight road has none"),
        (["--preview", "0.3", "--road", "curve"], "preview=0.3 needs instants="),
        (["--instants", "5", "--road", "curve"], "on a curved road needs preview="),
        (["--instants", "5", "--road", "curve", "--preview", "-1"], "preview=-1.0: must lie"),
        (["--preview", "0.3", "--filters", "none", "--road", "curve"], "add one to --filters"),
        (["--rate-invariant", "--filters", "none"], "add one to --filters"),
        (["--rate-invariant", "--instants", "5"], "rate_invariant=True builds the set"),
    ],
)
def test_bad_input_is_one_line_before_any_work(argv, message, tmp_path, capsys):
    bend = tmp_path / "bend.txt"
    bend.write_text("0 0\n20 0\n40 0.012\n100 0.012\n")
    argv = [str(bend) if a == "BEND" else a for a in argv]
    if message is None and "--path" in argv:  # model (3)'s every-instant filter runs fused
        if compiled.numba is None:
            pytest.skip("the fast extra is missing")
        _, cells = evaluate.parse_args(argv)
        assert cells and all(evaluation.runs_fused(c) and c.instants == 5 for c in cells)
        return
    if message is None:  # a named curve takes the radius, the file's road its own curvature
        _, cells = evaluate.parse_args([*argv, "--filters", "lccbf"])
        assert [c.radius for c in cells] == [50.0, None]
        return
    assert message in refused([*argv, "--out", str(tmp_path / "x")], capsys)
    assert not (tmp_path / "x.json").exists()


def test_a_class_in_the_folder_the_command_is_started_from(tmp_path):
    (tmp_path / "my_controller.py").write_text(
        "import numpy as np\n\n"
        "class Straight:\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "        return np.zeros((len(obs), 1), dtype=np.float32), state\n"
    )
    argv = [sys.executable, str(ROOT / "scripts" / "evaluate.py"), *QUICK, "--filters", "lccbf"]
    argv += ["--controllers", "my_controller:Straight", "--out", "out"]
    subprocess.run(argv, cwd=tmp_path, check=True, capture_output=True, text=True)
    (row,) = json.loads((tmp_path / "out.json").read_text())
    assert row["controller"] == "my_controller:Straight" and row["violations"] == 0


def test_the_filter_is_given_each_cells_own_disturbance(tmp_path, capsys):
    argv = [*QUICK, "--filters", "none", "lccbf", "--disturbance", "0.05", "0.1"]
    argv += ["--instants", "25", "--disturbance-bound", "same", "--out", str(tmp_path / "g")]
    rows, out = run(argv, capsys)
    bounds = {(r["filter"], r["disturbance"]): r["disturbance_bound"] for r in rows}
    assert bounds == {
        ("none", 0.05): None,
        ("none", 0.1): None,
        ("lccbf", 0.05): 0.05,
        ("lccbf", 0.1): 0.1,
    }
    assert " f dist " in next(line for line in out.splitlines() if "┃" in line)


def test_the_filter_is_given_each_cells_own_rate_limit(tmp_path, capsys):
    argv = [*QUICK, "--filters", "lccbf", "--steer-rate-max", "1", "2", "--instants", "25"]
    argv += ["--filter-steer-rate-max", "same", "--out", str(tmp_path / "r")]
    rows, out = run(argv, capsys)
    assert [(r["steer_rate_max"], r["filter_steer_rate_max"]) for r in rows] == [(1, 1), (2, 2)]
    assert " f rate " in next(line for line in out.splitlines() if "┃" in line)


def test_rate_invariant_reaches_the_cells_filter(tmp_path, capsys):
    argv = [*QUICK, "--filters", "lccbf", "--steer-rate-max", "1", "--instants", "5"]
    argv += ["--filter-steer-rate-max", "same", "--rate-invariant", "--out", str(tmp_path / "r")]
    _, cells = evaluate.parse_args(argv)
    assert [c.rate_invariant for c in cells] == [True]
    assert cells[0].design().rate_invariant and cells[0].design().invariant_set().level > 0
    rows, out = run(argv, capsys)
    assert [r["rate_invariant"] for r in rows] == [True]
    assert " rate inv " in next(line for line in out.splitlines() if "┃" in line)
