"""The algorithm and its hyperparameters: parsing, checks before training, run.json, load."""

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.noise import NormalActionNoise

import agents
from agents import train as train_cli
from agents.rl import algorithms, cli
from agents.rl.ppo import train
from agents.rl.runs import run_name

ROOT = Path(__file__).resolve().parents[3]
TINY_OFF_POLICY = {"learning_starts": 50, "batch_size": 16, "buffer_size": 1000}


def test_a_file_of_json_or_yaml_and_set_over_it(tmp_path):
    (tmp_path / "hp.json").write_text('{"learning_rate": 1e-4, "n_steps": 256}')
    (tmp_path / "hp.yaml").write_text("learning_rate: 0.0001\nn_steps: 256\n")
    (tmp_path / "hp.yml").write_text("policy_kwargs:\n  net_arch: [32, 32]\n")
    expected = {"learning_rate": 1e-4, "n_steps": 256}
    assert algorithms.read_hyperparameters(tmp_path / "hp.json") == expected
    assert algorithms.read_hyperparameters(tmp_path / "hp.yaml") == expected
    assert algorithms.read_hyperparameters(tmp_path / "hp.yml") == {
        "policy_kwargs": {"net_arch": [32, 32]}
    }
    given = algorithms.given_hyperparameters(
        tmp_path / "hp.yaml", ["n_steps=512", "lr=3e-4", "use_sde=true", "clip_range=x"]
    )
    assert given == {"learning_rate": 3e-4, "n_steps": 512, "use_sde": True, "clip_range": "x"}


@pytest.mark.parametrize(
    "text, message",
    [
        ("[1, 2]", "must hold a mapping of hyperparameter names to values"),
        ("{not json", "hp.json: not JSON"),
    ],
)
def test_a_file_that_is_no_mapping_is_refused_by_name(text, message, tmp_path):
    (tmp_path / "hp.json").write_text(text)
    with pytest.raises(ValueError, match=message):
        algorithms.read_hyperparameters(tmp_path / "hp.json")


def test_yaml_without_pyyaml_names_it(tmp_path, monkeypatch):
    (tmp_path / "hp.yaml").write_text("n_steps: 256\n")
    monkeypatch.setitem(sys.modules, "yaml", None)
    with pytest.raises(ImportError, match="needs PyYAML: pip install pyyaml"):
        algorithms.read_hyperparameters(tmp_path / "hp.yaml")


@pytest.mark.parametrize(
    "algorithm, key, nearest",
    [
        ("ppo", "lerning_rate", "learning_rate"),
        ("sac", "n_epochs", "n_steps"),
        ("td3", "tua", "tau"),
    ],
)
def test_an_unknown_key_is_refused_on_one_line_with_the_nearest(algorithm, key, nearest):
    with pytest.raises(ValueError) as error:
        algorithms.check_hyperparameters(algorithm, {key: 1})
    message = str(error.value)
    assert message == f"{key!r}: not a hyperparameter of {algorithm}; did you mean {nearest!r}?"
    with pytest.raises(ValueError, match="set by the training run itself"):
        algorithms.check_hyperparameters(algorithm, {"seed": 1})


def test_the_cli_choices_are_the_algorithms():
    assert tuple(algorithms.ALGORITHMS) == cli.ALGORITHM_CHOICES
    assert algorithms.ALGORITHMS == {"ppo": PPO, "sac": SAC, "td3": TD3}


def test_json_values_become_what_stable_baselines3_takes():
    kwargs = algorithms.model_kwargs({"action_noise": 0.2, "train_freq": [1, "episode"]})
    assert isinstance(kwargs["action_noise"], NormalActionNoise)
    assert kwargs["action_noise"]._sigma.tolist() == [0.2]
    assert kwargs["train_freq"] == (1, "episode")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--set", "lerning_rate=1e-4"], "did you mean 'learning_rate'?"),
        (["--set", "batch_size=0"], "ppo refuses its hyperparameters"),
        (["--set", "n_steps"], "not key=value"),
        (["--algorithm", "sac", "--cost-limit", "5"], "cost_limit needs PPO (on-policy), not sac"),
        (
            ["--algorithm", "td3", "--filter", "lccbf", "--corrected-actions"],
            "corrected_actions needs PPO (on-policy), not td3",
        ),
        (["--filt", "lccbf"], "unrecognized arguments: --filt lccbf"),
        (["--algo", "sac"], "unrecognized arguments: --algo sac"),
        (["--out", "pyproject.toml/run"], "lies under the file pyproject.toml, not a folder"),
    ],
)
def test_train_refuses_before_training(argv, message, capsys):
    with pytest.raises(SystemExit):
        train_cli.parse_args(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]


def test_train_parses_the_algorithm_and_its_hyperparameters(tmp_path):
    (tmp_path / "hp.json").write_text('{"learning_starts": 10, "tau": 0.01}')
    args = train_cli.parse_args(
        ["--algorithm", "sac", "--hyperparameters", str(tmp_path / "hp.json"), "--set", "tau=0.02"]
    )
    assert (args.algorithm, args.hyperparameters) == ("sac", {"learning_starts": 10, "tau": 0.02})


def test_the_on_policy_options_are_refused_with_sac_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="cost_limit needs PPO"):
        train(tmp_path / "run", timesteps=1, algorithm="sac", cost_limit=5.0)
    with pytest.raises(ValueError, match="not a hyperparameter of sac"):
        train(tmp_path / "run", timesteps=1, algorithm="sac", hyperparameters={"n_epochs": 3})
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("algorithm", ["sac", "td3"])
def test_off_policy_runs_are_recorded_and_load_as_their_class(algorithm, tmp_path):
    started = time.perf_counter()
    train(
        tmp_path / "run",
        filter="lccbf",
        task="track",
        timesteps=200,
        algorithm=algorithm,
        hyperparameters=TINY_OFF_POLICY,
        intervention_penalty=0.5,  # the env's wrappers work with any algorithm
    )
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["algorithm"] == algorithm and "ppo" not in run
    assert run["hyperparameters"] == {**algorithms.DEFAULTS[algorithm], **TINY_OFF_POLICY}
    assert run["hyperparameter_overrides"] == TINY_OFF_POLICY
    assert run["timesteps_trained"] == run["safety"]["steps"] == 200
    assert run["safety"]["violation_steps"] == 0 and run["safety"]["episodes"] == 1
    assert run["violations_curve"] == [[200, 0]]  # one point per 1024 steps, and the last
    policy = agents.load(tmp_path / "run")
    cls = {"sac": SAC, "td3": TD3}[algorithm]
    assert type(policy.model) is cls
    obs = np.zeros((3, 5), np.float32)
    action, _ = policy.predict(obs)
    assert action.shape == (3, 1) and np.all(np.abs(action) <= 1.0)
    assert time.perf_counter() - started < 15


def test_old_run_records_load_as_ppo_and_ppo_names_are_unchanged():
    policy = agents.load(ROOT / "agents/policies/track_lccbf")
    assert "algorithm" not in policy.run and type(policy.model) is PPO
    assert algorithms.recorded_algorithm(policy.run) == ("ppo", policy.run["ppo"])
    assert run_name("track", "lccbf", 0) == "track_lccbf_s0"
    assert run_name("track", "lccbf", 0, algorithm="sac") == "track_lccbf_sac_s0"
    named = run_name("track", "none", 1, cost_limit=5, hyperparameters={"n_steps": 512})
    assert named.startswith("track_none_d5_h") and named.endswith("_s1")
    assert named != run_name("track", "none", 1, cost_limit=5, hyperparameters={"n_steps": 256})


def test_a_load_of_a_model_under_another_algorithm_says_which(tmp_path):
    (tmp_path / "model.zip").write_bytes(
        (ROOT / "agents/policies/track_none/model.zip").read_bytes()
    )
    record = json.loads((ROOT / "agents/policies/track_none/run.json").read_text())
    (tmp_path / "run.json").write_text(json.dumps({**record, "algorithm": "sac"}))
    with pytest.raises(ValueError, match="not a stable-baselines3 SAC model"):
        agents.load(tmp_path)
    (tmp_path / "run.json").write_text(json.dumps({**record, "algorithm": "a2c"}))
    with pytest.raises(ValueError, match="must be one of ppo, sac, td3"):
        agents.load(tmp_path)


def test_progress_snapshots_the_record_and_model_before_each_call(tmp_path):
    out, seen = tmp_path / "run", []

    def progress(run):
        on_disk = json.loads((out / "progress.json").read_text())
        assert on_disk == json.loads(json.dumps(run)) and (out / "model.zip").is_file()
        seen.append((run["timesteps_trained"], len(run["learning_curve"])))

    hyperparameters = {"n_steps": 128, "batch_size": 64}
    train(
        out,
        task="track",
        timesteps=640,
        hyperparameters=hyperparameters,
        progress=progress,
        progress_every=200,
    )
    assert seen == [(200, 1), (400, 2), (600, 3)]  # from the first episode's end on
    assert not (out / "progress.json").exists()  # run.json holds the whole run
    assert json.loads((out / "run.json").read_text())["timesteps_trained"] == 640


def test_yaml_reads_numbers_as_json_does(tmp_path):
    # YAML 1.1 takes 3e-4 (no dot) for a string; a learning rate written so is still a number.
    (tmp_path / "hp.yaml").write_text("learning_rate: 3e-4\nclip_range: 2E-1\nname: big\n")
    read = algorithms.read_hyperparameters(tmp_path / "hp.yaml")
    assert read == {"learning_rate": 3e-4, "clip_range": 0.2, "name": "big"}
