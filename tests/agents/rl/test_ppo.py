"""PPO under the filters: env stack, rescaling, the safety callback, save/load, subprocesses."""

import math
import pickle
from functools import partial
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import SubprocVecEnv

from agents import evaluation, load
from agents.rl.callbacks import SafetyCounter
from agents.rl.ppo import make_env, train
from agents.rl.tasks import TrackTask
from wrappers import LCCBFFilter

ROOT = Path(__file__).resolve().parents[3]


def chain(env):
    names = []
    while hasattr(env, "env"):
        names.append(type(env).__name__)
        env = env.env
    return [*names, type(env).__name__]


def test_filter_innermost_then_task_then_rescale_then_monitor():
    names = chain(make_env("lccbf", "track"))
    assert names[:4] == ["RecordedMonitor", "PicklableRescaleAction", "TrackTask", "LCCBFFilter"]
    assert names[-1] == "LaneKeepLagEnv"
    assert isinstance(make_env("none", "center"), Monitor)


def test_the_filter_sees_physical_units_and_ppo_sees_unit_actions():
    env = make_env("lccbf", "center", delta_max=math.radians(20))
    np.testing.assert_array_equal(env.action_space.low, [-1.0])
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.5], np.float32))
    assert info["u_nominal"] == pytest.approx(0.5 * math.tan(math.radians(20)), rel=1e-6)
    filt = env.env.env
    assert isinstance(filt, LCCBFFilter) and filt.action_space.high[0] == pytest.approx(
        math.tan(math.radians(20))
    )


def test_safety_counter_equals_a_hand_count():
    env = make_env("lccbf", "track", time_limit=2.0)
    counter, hand = SafetyCounter(), {"steps": 0, "violation_steps": 0, "active": 0, "episodes": 0}
    for episode in range(3):
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(
                np.array([1.0 if episode % 2 else -1.0], np.float32)
            )
            done = terminated or truncated
            counter.update([info], [done])
            hand["steps"] += 1
            hand["violation_steps"] += info["violation"]
            hand["active"] += info["filter_active"]
            hand["episodes"] += done
    s = counter.summary()
    assert s["steps"] == hand["steps"] == 3 * 40
    assert s["violation_steps"] == hand["violation_steps"] == 0  # LCCBF from S_lc ∩ S~
    assert (
        s["filter_active_rate"] == pytest.approx(hand["active"] / hand["steps"])
        and hand["active"] > 0
    )
    assert s["episodes"] == hand["episodes"] == 3
    unfiltered = SafetyCounter()
    unfiltered.update([{"violation": True}, {"violation": False}], [False, False])
    unfiltered.update([{"violation": False}, {"violation": False}], [True, True])
    assert (
        unfiltered.summary()["violation_episodes"] == 1
        and unfiltered.summary()["violation_steps"] == 1
    )


@pytest.mark.slow
def test_training_under_lccbf_has_no_violation_from_the_first_step_and_round_trips(tmp_path):
    train(tmp_path / "run", filter="lccbf", task="track", timesteps=2048, seed=3)
    policy = load(tmp_path / "run")
    assert policy.run["safety"]["violation_steps"] == 0 and policy.run["safety"]["steps"] >= 2048
    assert (policy.task, policy.filter, policy.run["seed"]) == ("track", "lccbf", 3)
    obs = np.random.default_rng(0).normal(size=(16, 5)).astype(np.float32)
    again = load(tmp_path / "run" / "model.zip")
    np.testing.assert_array_equal(policy.predict(obs)[0], again.predict(obs)[0])
    expected, _ = policy.model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.predict(obs)[0], expected, rtol=1e-6)  # u_max = 1 here
    # scripts/evaluate.py takes the model file, with the task and control period it was trained on
    import json
    import subprocess
    import sys

    out = tmp_path / "eval"
    subprocess.run(
        [
            sys.executable,
            "scripts/evaluate.py",
            "--controllers",
            str(tmp_path / "run" / "model.zip"),
            "--filters",
            "lccbf",
            "--episodes",
            "50",
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    (row,) = json.loads(out.with_suffix(".json").read_text())
    assert (row["task"], row["dt"], row["violations"]) == ("track", 0.05, 0)


@pytest.mark.slow
def test_a_short_training_run_learns(tmp_path):
    train(tmp_path / "run", filter="none", task="center", timesteps=16_384, seed=0)
    policy = load(tmp_path / "run")
    cell = evaluation.Cell(
        controller="x.zip", filter="none", dt=0.05, episodes=200, init_set="lccbf"
    )
    trained = evaluation.summarize(cell, evaluation.evaluate(cell, policy, "numpy"))
    random = evaluation.Cell(
        controller="random", filter="none", dt=0.05, episodes=200, init_set="lccbf"
    )
    baseline = evaluation.summarize(random, evaluation.evaluate(random, None, "numpy"))
    assert trained["violation_rate"] < baseline["violation_rate"]
    curve = policy.run["learning_curve"]
    first, last = np.mean([r for _, r in curve[:20]]), np.mean([r for _, r in curve[-20:]])
    assert last > first + 20


def test_subproc_vec_env_pickles_and_registers_in_children():
    factory = partial(make_env, filter="lccbf", task="track")
    pickle.dumps(factory)
    venv = SubprocVecEnv([factory, factory])
    try:
        obs = venv.reset()
        assert obs.shape == (2, 5)
        obs, _, _, infos = venv.step(np.zeros((2, 1), np.float32))
        assert all("u_filtered" in info for info in infos)
    finally:
        venv.close()


def test_track_task_reference_and_observation():
    env = TrackTask(LCCBFFilter(__import__("gymnasium").make("LaneKeepLag-v0", dt=0.05)))
    obs, _ = env.reset(seed=1)
    assert obs.shape == (5,) and obs[3] == pytest.approx(0.0, abs=1e-6)  # starts on the reference
    for _ in range(100):
        obs, reward, _, _, info = env.step(np.zeros(1, np.float32))
    assert info["tracking_error"] == pytest.approx(abs(obs[3]), abs=1e-5)
    assert reward <= 1.0


def test_load_takes_exactly_the_path_given(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"typo\.zip: no such model file"):
        load("agents/policies/track_none/typo.zip")
    with pytest.raises(FileNotFoundError, match="no such model file"):
        load(tmp_path)  # a folder without model.zip
    fake = tmp_path / "model.zip"
    fake.write_bytes(b"not a zip")
    (tmp_path / "run.json").write_text("{}")
    with pytest.raises(ValueError, match=r"model\.zip: not a stable-baselines3 PPO model"):
        load(fake)
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "model.zip").write_bytes((ROOT / "agents/policies/track_none/model.zip").read_bytes())
    with pytest.raises(FileNotFoundError, match=r"run\.json: missing"):
        load(alone / "model.zip")


def test_a_loaded_policy_rebuilds_the_env_it_was_trained_on():
    policy = load(ROOT / "agents/policies/track_lccbf/model.zip")
    env = policy.make_env()
    assert chain(env)[:2] == ["TrackTask", "LCCBFFilter"] and chain(env)[-1] == "LaneKeepLagEnv"
    assert env.unwrapped.dt == policy.run["env_kwargs"]["dt"]
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5,)
    for _ in range(50):
        obs, _, _, _, info = env.step(policy.predict(obs)[0])
        assert not info["violation"]
    assert chain(policy.make_env(filter="none"))[:2] == ["TrackTask", "OrderEnforcing"]
    assert policy.make_env(xi=0.5).unwrapped.params.xi == 0.5


@pytest.mark.parametrize(("filt", "task"), [("lccbf", "track"), ("none", "center")])
def test_the_training_stack_pickles_and_steps_as_the_original(filt, task):
    env = make_env(filter=filt, task=task, intervention_penalty=0.5 if filt != "none" else 0.0)
    clone = pickle.loads(pickle.dumps(env))
    first, second = env.reset(seed=3)[0], clone.reset(seed=3)[0]
    assert np.array_equal(first, second)
    for command in np.linspace(-1.0, 1.0, 9, dtype=np.float32):
        ours, theirs = env.step(command[None]), clone.step(command[None])
        assert np.array_equal(ours[0], theirs[0]) and ours[1:4] == theirs[1:4]
        if ours[2] or ours[3]:
            assert np.array_equal(env.reset(seed=4)[0], clone.reset(seed=4)[0])


def test_subprocesses_run_the_training_stack():
    venv = SubprocVecEnv([lambda: make_env(filter="lccbf") for _ in range(2)])
    try:
        venv.seed(0)
        obs = venv.reset()
        obs, _, _, _ = venv.step(np.zeros((2, 1), dtype=np.float32))
        assert obs.shape == (2, 3) and np.all(np.isfinite(obs))
    finally:
        venv.close()
