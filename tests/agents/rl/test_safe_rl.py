"""The intervention penalty, PPO-Lagrangian and learning from corrected actions."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import KVWriter, Logger
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.rl.callbacks import CorrectedActionCallback, SafetyCallback
from agents.rl.ppo import PPO_SETTINGS, make_env, safety_summary, train
from agents.rl.runs import run_name
from agents.rl.safe_rl import (
    InterventionPenalty,
    LagrangeMultiplier,
    LagrangianReward,
    intervention_penalty,
    lagrangian_reward,
)

ROOT = Path(__file__).resolve().parents[3]


def drive(env, actions, seed=0):
    env.reset(seed=seed)
    return [env.step(np.array([a], np.float32)) for a in actions]


def test_the_penalty_is_c_times_the_squared_correction_in_physical_units():
    actions = np.random.default_rng(0).uniform(-1, 1, 60)
    plain = drive(make_env("lccbf", "track", delta_max=math.radians(30)), actions)
    penalised = drive(
        make_env("lccbf", "track", intervention_penalty=2.5, delta_max=math.radians(30)), actions
    )
    corrected = 0
    for (_, r0, *_), (_, r1, *_, info1) in zip(plain, penalised, strict=True):
        du = info1["u_filtered"] - info1["u_nominal"]  # physical: tan(30°) at a = 1
        assert info1["intervention_penalty"] == pytest.approx(2.5 * du**2, abs=1e-15)
        assert r1 == pytest.approx(r0 - 2.5 * du**2, abs=1e-12)
        corrected += info1["filter_active"]
        assert info1["filter_active"] == (info1["intervention_penalty"] > 0)
    assert corrected > 10
    assert intervention_penalty(3.0, 0.2, -0.3) == pytest.approx(0.75)


def test_the_penalty_needs_a_filter_and_a_valid_c():
    with pytest.raises(ValueError, match=r"intervention_penalty=1.0: needs a filter"):
        make_env("none", "track", intervention_penalty=1.0)
    with pytest.raises(ValueError, match=r"intervention_penalty=-1: must lie in \[0"):
        make_env("lccbf", "track", intervention_penalty=-1)
    import gymnasium as gym

    with pytest.raises(ValueError, match="needs a safety filter inside"):
        bare = InterventionPenalty(gym.make("LaneKeepLag-v0"), 1.0)
        bare.reset(seed=0)
        bare.step(np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="corrected_actions=True: need a filter"):
        train(Path("unused"), filter="none", corrected_actions=True, subproc=True, n_envs=2)
    with pytest.raises(ValueError, match=r"intervention_penalty=inf: must be finite"):
        make_env("lccbf", "track", intervention_penalty=math.inf)


def test_monitor_stores_the_episode_cost_and_the_task_return():
    env = make_env("none", "track", intervention_penalty=0.0, time_limit=2.0)
    steps = drive(env, np.ones(40))
    assert steps[-1][3] or steps[-1][2]  # the episode ended
    episode = steps[-1][4]["episode"]
    assert episode["cost"] == sum(s[4]["cost"] for s in steps) > 0
    assert episode["r"] == pytest.approx(sum(s[1] for s in steps), abs=1e-5)
    penalised = make_env("lccbf", "track", intervention_penalty=5.0, time_limit=2.0)
    steps = drive(penalised, np.ones(40))
    shaped = sum(s[1] for s in steps)
    task = steps[-1][4]["episode"]["r"]  # Monitor sits inside the penalty: the task's return
    penalties = sum(s[4]["intervention_penalty"] for s in steps)
    assert task == pytest.approx(shaped + penalties, abs=1e-4) and penalties > 0


def adam_steps(gradients, lr, b1=0.9, b2=0.999, eps=1e-8):
    """λ after Adam ascent steps on ``gradients``, projected onto λ >= 0, written out."""
    lam = m = v = 0.0
    for t, g in enumerate(gradients, start=1):
        m, v = b1 * m + (1 - b1) * g, b2 * v + (1 - b2) * g * g
        lam = max(0.0, lam + lr * (m / (1 - b1**t)) / (math.sqrt(v / (1 - b2**t)) + eps))
    return lam


def test_dual_ascent_is_projected_adam_on_the_episode_cost_gap():
    m = LagrangeMultiplier(cost_limit=5.0, lr=0.1)
    assert m.update([10.0, 20.0]) == pytest.approx(0.1)  # Adam's first step is lr * sign
    assert m.update([]) == pytest.approx(0.1)  # no episode ended: no step
    assert m.update([100.0]) == pytest.approx(adam_steps([10.0, 95.0], 0.1))
    assert m.update([0.0]) == pytest.approx(adam_steps([10.0, 95.0, -5.0], 0.1))
    low = LagrangeMultiplier(cost_limit=50.0, lr=0.1)
    assert low.update([0.0]) == 0.0  # projected onto λ >= 0
    for bad, match in (
        (dict(cost_limit=-1.0), "cost_limit=-1.0"),
        (dict(cost_limit=math.inf), "cost_limit=inf: must be finite"),
        (dict(cost_limit=1.0, lr=0.0), "lagrangian_lr=0.0"),
    ):
        with pytest.raises(ValueError, match=match):
            LagrangeMultiplier(**bad)
    assert lagrangian_reward(1.0, 1.0, 3.0) == pytest.approx((1 - 3) / 4)
    assert lagrangian_reward(0.5, 0.0, 0.0) == 0.5


def test_the_lagrangian_vec_env_shapes_every_reward_at_the_current_multiplier():
    plain = DummyVecEnv([lambda: make_env("none", "track")] * 2)
    shaped = LagrangianReward(
        DummyVecEnv([lambda: make_env("none", "track")] * 2), LagrangeMultiplier(5.0, value=2.0)
    )
    for venv in (plain, shaped):
        venv.seed(4)
        venv.reset()
    actions = np.ones((2, 1), np.float32)
    for _ in range(30):
        _, r0, _, infos = plain.step(actions)
        _, r1, _, _ = shaped.step(actions)
        costs = np.array([info["cost"] for info in infos])
        np.testing.assert_allclose(r1, (r0 - 2.0 * costs) / 3.0, rtol=1e-6)
    assert costs.sum() > 0


class Records(KVWriter):
    """A logger output that keeps every dump."""

    def __init__(self):
        self.dumps = []

    def write(self, key_values, key_excluded, step=0):
        self.dumps.append(dict(key_values))


def test_the_shaped_lagrangian_steps_lambda_on_each_rollouts_episode_costs(tmp_path):
    train(
        tmp_path,
        filter="none",
        task="track",
        timesteps=2048,
        cost_limit=20.0,
        lagrangian_lr=0.02,
        lagrangian="shaped",
    )
    run = json.loads((tmp_path / "run.json").read_text())
    (end1, lam1), (end2, lam2) = run["lagrange_multiplier_curve"]
    first = [c for t, c in run["cost_curve"] if t <= end1]
    second = [c for t, c in run["cost_curve"] if end1 < t <= end2]
    gaps = [np.mean(first) - 20.0, np.mean(second) - 20.0]
    assert lam1 == pytest.approx(adam_steps(gaps[:1], 0.02))
    assert lam2 == pytest.approx(adam_steps(gaps, 0.02))
    assert lam2 > lam1 > 0  # the untrained policy leaves the lane for most of each episode
    assert run["cost_limit"] == 20.0 and run["lagrangian_lr"] == 0.02
    assert run["lagrangian"] == "shaped"
    assert "final lambda" in safety_summary(run)


def test_safety_logs_are_named_as_what_they_count():
    model = PPO(
        "MlpPolicy", DummyVecEnv([lambda: make_env("lccbf", "track")]), seed=0, **PPO_SETTINGS
    )
    records = Records()
    model.set_logger(Logger(folder=None, output_formats=[records]))
    model.learn(total_timesteps=2048, callback=SafetyCallback())
    logged = records.dumps[-1]
    assert logged["safety/violations_total"] == 0  # LCCBF from S_lc ∩ S~
    assert logged["safety/episode_cost"] == 0.0
    assert 0 < logged["safety/filter_active_rate"] <= 1
    assert "safety/violation_episodes_total" in logged and "safety/violations" not in logged


class CheckStoredActions(BaseCallback):
    """Runs after CorrectedActionCallback: what the buffer holds at the end of the rollout."""

    def __init__(self):
        super().__init__()
        self.sampled, self.filtered, self.active, self.checked = [], [], [], 0

    def _on_step(self):
        self.sampled.append(self.locals["actions"][:, 0].copy())
        self.filtered.append([info["u_filtered"] for info in self.locals["infos"]])
        self.active.append([info["filter_active"] for info in self.locals["infos"]])
        return True

    def _on_rollout_end(self):
        import torch

        buffer, active = self.model.rollout_buffer, np.array(self.active)
        stored = buffer.actions[..., 0]
        np.testing.assert_allclose(stored[active], np.array(self.filtered)[active], rtol=1e-6)
        np.testing.assert_array_equal(stored[~active], np.array(self.sampled)[~active])
        obs = torch.as_tensor(buffer.observations.reshape(-1, buffer.observations.shape[-1]))
        with torch.no_grad():
            _, log_prob, _ = self.model.policy.evaluate_actions(
                obs, torch.as_tensor(buffer.actions.reshape(-1, 1))
            )
        np.testing.assert_allclose(buffer.log_probs.ravel(), log_prob.numpy(), rtol=1e-5)
        self.checked += active.sum()
        self.sampled, self.filtered, self.active = [], [], []


def test_corrected_actions_store_the_filtered_command_with_its_log_probability():
    model = PPO(
        "MlpPolicy", DummyVecEnv([lambda: make_env("lccbf", "track")] * 2), seed=0, **PPO_SETTINGS
    )
    check = CheckStoredActions()
    model.learn(total_timesteps=2048, callback=CallbackList([CorrectedActionCallback(1.0), check]))
    assert check.checked > 500  # the untrained policy is corrected often


def test_run_names_say_task_filter_and_seed():
    assert run_name("track", "lccbf", 2) == "track_lccbf_s2"
    assert run_name("track", "lccbf", 0, 0.5, None, True) == "track_lccbf_c0.5_corrected_s0"
    assert run_name("track", "none", 1, cost_limit=5.0, xi=0.0) == "track_none_xi0_d5_s1"


@pytest.mark.slow
def test_train_names_the_tensorboard_run_and_prints_the_safety_summary(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.train",
            "--filter",
            "lccbf",
            "--task",
            "track",
            "--timesteps",
            "1024",
            "--seed",
            "4",
            "--intervention-penalty",
            "0.5",
            "--no-progress",
            "--tensorboard",
            str(tmp_path / "tb"),
            "--out",
            str(tmp_path / "run"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    assert "safety during training: 0 of " in result.stdout
    assert "steps out of the lane; 0 of 5 episodes left it" in result.stdout
    assert "lccbf active in" in result.stdout
    (folder,) = (tmp_path / "tb").iterdir()
    assert folder.name == "track_lccbf_c0.5_s4_1"
    events = EventAccumulator(str(folder))
    events.Reload()
    assert {"safety/violations_total", "safety/episode_cost"} <= set(events.Tags()["scalars"])
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["intervention_penalty"] == 0.5 and run["safety"]["violation_steps"] == 0
    bad = subprocess.run(
        [sys.executable, "-m", "agents.train", "--intervention-penalty", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--intervention-penalty needs a --filter" in bad.stderr
    for argv, message in (
        (["--lagrangian-lr", "0.1"], "--lagrangian-lr needs --cost-limit"),
        (["--cost-limit", "-1"], "cost_limit=-1.0: must lie in [0"),
        (["--xi", "nan"], "xi=nan: must be finite"),
        (["--filter", "lccbf", "--intervention-penalty", "1e308"], "1e+06]"),
    ):
        bad = subprocess.run(
            [sys.executable, "-m", "agents.train", *argv], cwd=ROOT, capture_output=True, text=True
        )
        assert bad.returncode == 2 and message in bad.stderr, bad.stderr
