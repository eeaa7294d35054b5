"""The sweep's search: spec strings into Tune's search spaces, the draw, ASHA, the checks that
come before Ray, and a trial's identity with its algorithm and hyperparameters."""

import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("ray")

import ray
from ray import tune
from ray.tune.schedulers import ASHAScheduler
from ray.tune.search.sample import Categorical, Float, Integer, LogUniform, Uniform

from agents.experiments import distributed, search, sweep, tuning

ROOT = Path(__file__).resolve().parents[3]


def test_specs_become_tunes_search_spaces():
    key, domain = search.parse_spec("lr=loguniform:1e-5:1e-3")
    assert key == "learning_rate" and isinstance(domain, Float)
    assert isinstance(domain.get_sampler(), LogUniform)
    assert (domain.lower, domain.upper) == (1e-5, 1e-3)
    _, domain = search.parse_spec("gamma=uniform:0.9:0.999")
    assert isinstance(domain.get_sampler(), Uniform) and domain.upper == 0.999
    _, domain = search.parse_spec("n_epochs=randint:3:11")
    assert isinstance(domain, Integer) and (domain.lower, domain.upper) == (3, 11)
    _, domain = search.parse_spec("batch_size=choice:64,128,x")
    assert isinstance(domain, Categorical) and domain.categories == [64, 128, "x"]
    assert search.parse_spec("n_steps=grid:256,512") == ("n_steps", tune.grid_search([256, 512]))


@pytest.mark.parametrize(
    "spec, message",
    [
        ("lr", "not KEY=FORM:ARGS"),
        ("lr=normal:0:1", "not KEY=FORM:ARGS"),
        ("lr=uniform:1", "uniform takes two numbers"),
        ("lr=uniform:a:b", "uniform takes two numbers"),
        ("lr=uniform:2:1", "needs finite bounds A < B"),
        ("lr=uniform:0:inf", "needs finite bounds A < B"),
        ("lr=loguniform:0:1", "loguniform needs 0 < A"),
        ("n_steps=randint:1.5:4", "randint takes integers"),
        ("n_steps=choice:", "choice needs values"),
    ],
)
def test_a_bad_spec_is_refused_on_one_line(spec, message):
    with pytest.raises(ValueError, match=message) as error:
        search.parse_spec(spec)
    assert "\n" not in str(error.value)


def test_the_draw_is_tunes_and_the_same_for_the_same_seed():
    space = search.search_space(["lr=loguniform:1e-5:1e-3", "n_steps=grid:256,512"], "ppo")
    drawn = search.draw(space, 3, seed=0)
    assert len(drawn) == 6 and [c["n_steps"] for c in drawn] == [256, 512] * 3
    assert all(1e-5 <= c["learning_rate"] <= 1e-3 for c in drawn)
    assert len({c["learning_rate"] for c in drawn}) == 6
    assert drawn == search.draw(space, 3, seed=0) != search.draw(space, 3, seed=1)
    assert search.draw({}, 5, seed=0) == [{}]


def sweep_args(*argv):
    return sweep.parse_args(["--filters", "lccbf", "--seeds", "0", "--timesteps", "512", *argv])


def test_the_search_crosses_the_grid_and_sets_settings_and_hyperparameters():
    args = sweep_args(
        "--filters",
        "none",
        "lccbf",
        "--seeds",
        "0",
        "1",
        "--set",
        "n_steps=256",
        "--search",
        "lr=loguniform:1e-5:1e-3",
        "intervention_penalty=choice:0.5,2",
        "--samples",
        "2",
    )
    trials = sweep.grid(args)
    lccbf = [t for t in trials if t.filter == "lccbf"]
    assert len(lccbf) == 4 and len({t.name for t in trials}) == len(trials)
    assert all(t.hyperparameters["n_steps"] == 256 for t in trials)
    assert {t.intervention_penalty for t in lccbf} <= {0.5, 2}
    assert all(t.intervention_penalty == 0 for t in trials if t.filter == "none")  # no filter
    assert [t.name for t in sweep.grid(args)] == [t.name for t in trials]  # drawn again: same


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--search", "lern=uniform:1:2"], "did you mean 'learning_rate'?"),
        (["--search", "lr=uniform:1:2", "lr=uniform:1:3"], "--search learning_rate: given twice"),
        (["--search", "batch_size=randint:1:64"], "--search batch_size=1: ppo refuses"),
        (["--search", "intervention_penalty=uniform:-1:1"], "must lie in [0"),
        (["--search", "cost_limit=choice:none,5,-2"], "--search cost_limit=-2"),
        (["--search", "lagrangian_lr=uniform:0.01:0.1"], "needs a cost limit"),
        (["--algorithm", "sac", "--cost-limits", "5"], "cost_limit needs PPO (on-policy), not sac"),
        (["--algorithm", "td3", "--search", "cost_limit=uniform:1:5"], "needs PPO (on-policy)"),
        (["--set", "n_step=3"], "'n_step': not a hyperparameter of ppo; did you mean 'n_steps'?"),
        (["--grace-period", "100"], "--grace-period needs --scheduler asha"),
        (["--scheduler", "asha", "--grace-period", "0"], "must lie in [1, --timesteps]"),
        (["--samples", "0"], "--samples 0: must be >= 1"),
        (["--scheduler", "hyperband"], "invalid choice"),
        (["--filter", "lccbf"], "unrecognized arguments: --filter lccbf"),
        (["--sample", "3"], "unrecognized arguments: --sample 3"),
    ],
)
def test_bad_search_arguments_are_refused_before_ray(argv, message, capsys):
    with pytest.raises(SystemExit):
        sweep_args(*argv)
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert message in last
    assert not ray.is_initialized()


def test_an_out_under_a_file_is_refused_at_once_without_ray(tmp_path):
    (tmp_path / "somefile").write_text("")
    started = time.perf_counter()
    result = subprocess.run(
        [sys.executable, "-m", "agents.sweep", "--out", str(tmp_path / "somefile" / "sub")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and time.perf_counter() - started < 10
    (line,) = result.stderr.strip().splitlines()[-1:]
    assert line.endswith("lies under the file " + str(tmp_path / "somefile") + ", not a folder")
    assert "Traceback" not in result.stderr and not (tmp_path / "somefile" / "sub").exists()


def test_an_unwritable_out_is_refused(tmp_path, monkeypatch, capsys):
    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("agents.rl.runs.tempfile.TemporaryFile", refuse)
    with pytest.raises(SystemExit):
        sweep_args("--out", str(tmp_path / "new"))
    assert "cannot write in" in capsys.readouterr().err


def test_asha_is_handed_to_the_tuner_with_its_metric_and_clock(tmp_path, monkeypatch):
    args = sweep_args("--scheduler", "asha", "--grace-period", "128", "--reduction-factor", "3")
    scheduler = tuning.scheduler(search.scheduler_settings(args))
    assert isinstance(scheduler, ASHAScheduler)
    stated = (scheduler._time_attr, scheduler._metric, scheduler._mode, scheduler._max_t)
    assert stated == ("timesteps", "final_return", "max", 512)
    assert [rung for rung, _ in scheduler._brackets[0]._rungs] == [384, 128]  # grace x 3
    assert search.report_interval(args) == 64 and search.report_interval(sweep_args()) is None
    assert search.scheduler_settings(sweep_args()) is None
    built = {}

    class Tuner:
        def __init__(self, trainable, param_space, tune_config, run_config):
            built.update(space=param_space, config=tune_config)

        def fit(self):
            return type("Results", (), {"errors": []})()

    monkeypatch.setattr(tune, "Tuner", Tuner)
    configs = [{"name": "a"}, {"name": "b"}]
    tuning.tune_trials(sweep.run_trial, configs, tmp_path, 2, sweep.trial_dirname, scheduler)
    assert built["config"].scheduler is scheduler and built["config"].max_concurrent_trials == 2
    assert built["space"] == {"config": tune.grid_search(configs)}


def test_a_trials_identity_holds_its_algorithm_and_hyperparameters(tmp_path):
    trial = sweep.Trial(
        filter="lccbf", timesteps=64, algorithm="sac", hyperparameters={"tau": 0.01}
    )
    out = tmp_path / trial.name
    out.mkdir()
    (out / "model.zip").write_bytes(b"")
    record = {**trial.settings(), "env_kwargs": {"xi": trial.xi}, "n_envs": 1}
    (out / "run.json").write_text(json.dumps(record))
    assert sweep.finished(trial, out)
    assert trial.name == "track_lccbf_sac_xi0.3_h" + trial.name.split("_h")[1]
    for other in (
        dataclasses.replace(trial, algorithm="td3"),
        dataclasses.replace(trial, hyperparameters={"tau": 0.02}),
        dataclasses.replace(trial, hyperparameters={}),
    ):
        assert not sweep.finished(other, out) and other.name != trial.name
    curves = {"learning_curve": [[200, 1.0]], "cost_curve": [[200, 0.0]], "train_seconds": 1.0}
    safety = {"violation_steps": 0, "violation_episodes": 0, "episodes": 1, "steps": 200}
    table_folder = tmp_path / "trials" / trial.name
    table_folder.mkdir(parents=True)
    record |= {**curves, "safety": {**safety, "filter_active_rate": 0.5}}
    (table_folder / "run.json").write_text(json.dumps(record))
    (row,) = sweep.table(tmp_path)
    assert (row["name"], row["algorithm"], row["hp_tau"]) == (trial.name, "sac", 0.01)
    assert len({trial, dataclasses.replace(trial, hyperparameters={"tau": 0.01})}) == 1


@pytest.fixture(scope="module")
def local_ray():
    started = distributed.start(num_cpus=2)
    yield started
    started.shutdown()


@pytest.mark.slow
def test_asha_stops_the_worse_trial_and_a_rerun_trains_nothing(local_ray, tmp_path, capsys):
    argv = [
        *("--timesteps", "800", "--episodes", "5", "--deploy-filters", "lccbf"),
        *("--set", "n_steps=200", "--set", "batch_size=50", "--workers", "1"),
        # One at a time: the second trial meets the first's return at the rung. The centre
        # task returns about 195 an episode from the start, tracking about 155: it is stopped.
        *("--tasks", "center", "track", "--search", "lr=grid:0.0003"),
        *("--scheduler", "asha", "--grace-period", "400", "--out", str(tmp_path)),
    ]
    rows = sweep.main(sweep_args(*argv))
    trained = {r["task"]: r["timesteps_trained"] for r in rows}
    assert trained["track"] < 800 <= trained["center"], rows  # stopped at the first rung
    assert all(r["hp_learning_rate"] == 0.0003 for r in rows)
    assert all("lccbf_violation_rate" in r for r in rows)  # a stopped trial is evaluated too
    capsys.readouterr()
    assert sweep.main(sweep_args(*argv)) == rows
    assert "2 trials: 2 finished, 0 to train" in capsys.readouterr().out
