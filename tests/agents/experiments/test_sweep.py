"""agents.sweep on a local Ray: the grid, a two-trial sweep with a tiny budget, and its resume."""

import json
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("ray")

from agents import evaluation
from agents.experiments import distributed, sweep, tuning
from agents.experiments.trials import trial_of

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def local_ray():
    ray = distributed.start(num_cpus=2)
    yield ray
    ray.shutdown()


def test_the_grid_is_the_product_less_what_means_nothing_without_a_filter():
    args = sweep.parse_args(
        [
            "--filters",
            "none",
            "lccbf",
            "--penalties",
            "0",
            "1",
            "--cost-limits",
            "none",
            "5",
            "--corrected-actions",
            "off",
            "on",
            "--seeds",
            "0",
            "1",
        ]
    )
    trials = sweep.grid(args)
    # none: 2 limits x 2 seeds; lccbf: 2 penalties x 2 limits x 2 corrected x 2 seeds
    assert len(trials) == 4 + 16 == len({t.name for t in trials})
    assert all(
        t.intervention_penalty == 0 and not t.corrected_actions
        for t in trials
        if t.filter == "none"
    )
    names = {t.name for t in trials}
    assert {"track_none_xi0.3_d5_ppolag_s1", "track_lccbf_xi0.3_c1_d5_ppolag_corrected_s0"} <= names
    assert sweep.Trial(filter="lccbf", seed=2).variant == "track_lccbf_xi0.3"


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--cost-limits", "-1"], "a cost limit is 'none' or a finite number >= 0"),
        (["--cost-limits", "inf"], "a cost limit is 'none' or a finite number >= 0"),
        (["--lags", "nan"], "--lags [nan]: each must be a finite number >= 0"),
        (["--penalties", "inf"], "--penalties [inf]: each must be a finite number >= 0"),
        (["--seeds", "-1"], "seeds are integers >= 0"),
        (["--filters", "none", "--penalties", "1"], "the grid is empty"),
        (["--lags", "0.3", "0.30000001"], "two trials would share the folder track_lccbf_xi0.3_s0"),
        (
            ["--filters", "bscbf", "--lags", "0"],
            "filter bscbf, lag 0 s: xi=0.0: BSCBFFilter divides",
        ),
        (["--lags", "0.0000001"], "must be 0 (the lag-free model (2)) or >= 1e-06 s"),
        (["--deploy-lags", "10"], "filter lccbf, lag 10 s: init_set='lccbf': none of"),
        (["--out", "pyproject.toml"], "is a file, not a folder"),
        (["--deploy-lags", "soon"], "a lag is 'own' or a finite number of seconds"),
        (["--penalties", "-0.5"], "each must be a finite number >= 0"),
        (["--timesteps", "0"], "must be positive"),
        (["--filters", "lcbf"], "invalid choice"),
        (["--lagrangians", "shaped"], "--lagrangians needs a cost limit"),
        (["--censored-actions", "on", "--algorithm", "sac"], "censored_actions needs PPO"),
        (
            ["--censored-actions", "on", "--penalties", "1"],
            "the censored likelihood does not see",
        ),
        (
            ["--corrected-actions", "on", "--censored-actions", "on", "--filters", "lccbf"],
            "corrected and censored actions exclude each other",
        ),
        (
            [
                "--cost-limits",
                "2",
                "--set",
                'policy_kwargs={"net_arch": {"pi": [8]}}',
                "--set",
                "normalize_advantage=true",
                "--filters",
                "none",
            ],
            "normalize_advantage=True: lagrangian 'ppo-lag'",
        ),
    ],
)
def test_bad_arguments_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit):
        sweep.parse_args(argv)
    assert message in capsys.readouterr().err


def test_deployments_name_their_columns():
    trial = sweep.Trial(filter="none", xi=0.0)
    cells = sweep.deployments(trial, ["none", "lccbf"], [sweep.OWN, 0.3, 0.0])
    assert [d.key for d in cells] == ["none", "none_xi0.3", "lccbf", "lccbf_xi0.3"]


def test_ray_tasks_give_the_rows_of_the_sequential_engine(local_ray):
    cells = [
        evaluation.Cell(filter=f, episodes=40, xi=xi)
        for f in ("none", "lccbf")
        for xi in (0.3, 0.5)
    ]
    landed = {}
    rows = distributed.evaluate_cells(cells, "numpy", on_row=landed.__setitem__)
    assert sorted(landed) == [0, 1, 2, 3]  # each handed over as its task returned
    for i, (cell, row) in enumerate(zip(cells, rows, strict=True)):
        alone = evaluation.summarize(cell, evaluation.evaluate(cell, path="numpy"))
        assert row == landed[i] == alone


def test_evaluate_py_runs_its_cells_on_ray(local_ray, tmp_path):
    from agents.experiments import evaluate

    model = "agents/policies/track_none/model.zip"
    argv = [
        "--controllers",
        "linear",
        model,
        "--filters",
        "none",
        "lccbf",
        "--episodes",
        "30",
        "--path",
        "numpy",
    ]
    on_ray = evaluate.main(*evaluate.parse_args([*argv, "--ray", "--out", str(tmp_path / "r")]))
    alone = evaluate.main(*evaluate.parse_args([*argv, "--out", str(tmp_path / "s")]))
    assert on_ray == alone and [r["controller"] for r in on_ray][-1] == model
    with pytest.raises(SystemExit):
        evaluate.parse_args(["--address", "auto"])  # --address needs --ray


def sweep_args(out, *extra):
    return sweep.parse_args(
        [
            "--filters",
            "none",
            "lccbf",
            "--seeds",
            "0",
            "--timesteps",
            "64",
            "--episodes",
            "10",
            "--out",
            str(out),
            *extra,
        ]
    )


@pytest.mark.slow
def test_a_two_trial_sweep_writes_one_table_and_resumes(local_ray, tmp_path, capsys):
    rows = sweep.main(sweep_args(tmp_path))
    assert [r["name"] for r in rows] == ["track_lccbf_xi0.3_s0", "track_none_xi0.3_s0"]
    lccbf, none = rows
    assert lccbf["train_violation_steps"] == 0 and none["train_violation_steps"] > 0
    assert lccbf["lccbf_violation_rate"] == 0.0 and lccbf["none_episodes"] == 10
    for row in rows:
        folder = tmp_path / "trials" / row["name"]
        assert (folder / "model.zip").is_file() and (folder / "run.json").is_file()
    table = json.loads((tmp_path / "results.json").read_text())
    assert table == json.loads(json.dumps(rows))
    assert (tmp_path / "results.csv").read_text().splitlines()[0].startswith("name,variant,")
    # Run again: nothing is trained or evaluated twice.
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "trials").rglob("*.json")}
    capsys.readouterr()
    assert sweep.main(sweep_args(tmp_path)) == rows
    assert "2 trials: 2 finished, 0 to train" in capsys.readouterr().out
    assert stamps == {p: p.stat().st_mtime_ns for p in (tmp_path / "trials").rglob("*.json")}
    # An interrupted trial (no run.json) is trained again, alone, and loses its old cells;
    # a new deployment is added to both.
    (tmp_path / "trials" / "track_none_xi0.3_s0" / "run.json").unlink()
    stale = tmp_path / "trials" / "track_none_xi0.3_s0" / "evaluations.json"
    stale.write_text(json.dumps({"lccbf": {"episodes": 10, "violation_rate": 0.123}}))
    again = sweep.main(sweep_args(tmp_path, "--deploy-lags", "own", "0.5"))
    assert "2 trials: 1 finished, 1 to train" in capsys.readouterr().out
    assert again[0]["train_seconds"] == lccbf["train_seconds"]  # not retrained
    assert again[0]["lccbf_violation_rate"] == lccbf["lccbf_violation_rate"]
    assert again[1]["lccbf_violation_rate"] != 0.123  # evaluated again, on the new model
    assert "lccbf_xi0.5_violation_rate" in again[1] and "lccbf_xi0.5_violation_rate" in again[0]
    # A copied folder is not a trial of the sweep: the table leaves it out, and says so.
    import shutil

    shutil.copytree(
        tmp_path / "trials" / "track_none_xi0.3_s0", tmp_path / "trials" / "track_none_xi0.3_s0.bak"
    )
    with pytest.warns(UserWarning, match=r"s0\.bak: not a trial of this sweep"):
        assert [r["name"] for r in sweep.table(tmp_path)] == [r["name"] for r in again]
    # Another budget into the same folder would overwrite finished trials: refused up front.
    with pytest.raises(ValueError, match="holds a finished run with other settings"):
        sweep.main(
            sweep.parse_args(
                ["--filters", "lccbf", "--seeds", "0", "--timesteps", "128", "--out", str(tmp_path)]
            )
        )


def test_a_trial_with_other_settings_is_not_finished(tmp_path):
    trial = sweep.Trial(filter="lccbf", timesteps=64)
    out = tmp_path / trial.name
    out.mkdir()
    (out / "model.zip").write_bytes(b"")
    from agents.rl.ppo import PPO_SETTINGS

    record = {  # as agents.train wrote it before there were algorithms: PPO's
        **{key: value for key, value in trial.settings().items() if "hyperparameter" not in key},
        "env_kwargs": {"xi": trial.xi},
        "ppo": PPO_SETTINGS,
        "n_envs": 1,
        "lagrangian_lr": None,
    }
    del record["algorithm"]
    (out / "run.json").write_text(json.dumps(record))
    assert sweep.finished(trial, out)
    assert not sweep.finished(sweep.Trial(filter="lccbf", timesteps=128), out)
    assert not sweep.finished(sweep.Trial(filter="lccbf", timesteps=64, xi=0.5), out)
    assert not sweep.finished(trial, tmp_path / "elsewhere")
    (out / "model.zip").unlink()
    assert not sweep.finished(trial, out)  # a run without its model is not finished
    (out / "model.zip").write_bytes(b"")
    (out / "run.json").write_text(json.dumps({**record, "ppo": {"n_steps": 2048}}))
    assert not sweep.finished(trial, out)  # PPO's settings have changed since


def test_a_lagrangian_trial_is_of_its_variant_and_older_records_are_shaped(tmp_path):
    args = sweep.parse_args(
        ["--filters", "none", "--cost-limits", "none", "2", "--lagrangians", "ppo-lag", "shaped"]
    )
    names = [t.name for t in sweep.grid(args)]
    for seed in (0, 1, 2):
        assert {f"track_none_xi0.3_s{seed}", f"track_none_xi0.3_d2_ppolag_s{seed}"} <= set(names)
        assert f"track_none_xi0.3_d2_s{seed}" in names  # the shaped one keeps its old name
    assert len(names) == 9
    shaped = sweep.Trial(cost_limit=2.0, lagrangian="shaped", timesteps=64)
    out = tmp_path / shaped.name
    out.mkdir()
    (out / "model.zip").write_bytes(b"")
    record = {**json.loads(json.dumps(shaped.settings())), "env_kwargs": {"xi": 0.3}, "n_envs": 1}
    del record["lagrangian"]  # written before there were two variants
    (out / "run.json").write_text(json.dumps(record))
    assert sweep.finished(shaped, out)
    assert not sweep.finished(sweep.Trial(cost_limit=2.0, timesteps=64), out)
    assert trial_of(record) == shaped


@pytest.mark.slow
def test_benchmark_sweep_times_the_same_trials_here_and_on_tune(local_ray, tmp_path):
    from agents.experiments import benchmark_sweep

    args = benchmark_sweep.parse_args(["--tiny", "1", "--rounds", "1", "--out", str(tmp_path)])
    record = benchmark_sweep.main(args)
    (only,) = record["overhead_rounds"]
    assert only["here"] > 0 and only["tune"] > 0 and record["grid"] is None
    assert record["per_trial_overhead"] == pytest.approx(only["tune"] - only["here"])
    for where in ("tiny_here_0", "tiny_tune_0"):  # the same trial, trained in both places
        assert (tmp_path / where / "trials" / "track_lccbf_xi0.3_s0" / "run.json").is_file()


def test_an_interrupted_tune_run_stops_the_sweep(tmp_path, monkeypatch):
    """Tune returns quietly on Ctrl-C; the sweep must not go on as if the trials were done."""
    monkeypatch.setattr(distributed, "start", lambda *a, **k: None)
    monkeypatch.setattr(tuning, "tune_trials", lambda *a, **k: None)  # trained nothing
    with pytest.raises(SystemExit, match="interrupted: 2 of 2 trials unfinished; run the same"):
        sweep.train_trials([sweep.Trial(seed=0), sweep.Trial(seed=1)], tmp_path, 2, None)
