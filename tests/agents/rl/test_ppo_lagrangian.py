"""PPO-Lagrangian as OmniSafe's PPOLag: GAE, the combined advantage, λ, the cost critic."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.rl import algorithms
from agents.rl.policy import load
from agents.rl.ppo import make_env, train
from agents.rl.ppo_lagrangian import PPOLagrangian, combined_advantage, gae
from agents.rl.runs import run_name
from agents.rl.safe_rl import LagrangeMultiplier

ROOT = Path(__file__).resolve().parents[3]
SMALL = {"n_steps": 128, "batch_size": 64, "n_epochs": 2, "policy_kwargs": {"net_arch": [16, 16]}}


def test_gae_is_stable_baselines3s_on_random_rollouts():
    rng = np.random.default_rng(0)
    n_steps, n_envs, gamma, lam = 17, 3, 0.97, 0.9
    space = gym.spaces.Box(-1, 1, (2,), np.float32)
    buffer = RolloutBuffer(n_steps, space, space, n_envs=n_envs, gamma=gamma, gae_lambda=lam)
    rewards, values = rng.normal(size=(2, n_steps, n_envs))
    starts = (rng.random((n_steps, n_envs)) < 0.2).astype(float)
    for t in range(n_steps):
        buffer.add(
            np.zeros((n_envs, 2)),
            np.zeros((n_envs, 2)),
            rewards[t],
            starts[t],
            torch.as_tensor(values[t]),
            torch.zeros(n_envs),
        )
    last_values, last_dones = rng.normal(size=n_envs), np.array([0.0, 1.0, 0.0])
    buffer.compute_returns_and_advantage(torch.as_tensor(last_values), last_dones)
    advantages, returns = gae(rewards, values, starts, last_values, last_dones, gamma, lam)
    np.testing.assert_allclose(advantages, buffer.advantages, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(returns, buffer.returns, rtol=1e-5, atol=1e-6)


def forward_gae(rewards, values, ends, last_value, gamma, lam):
    """One env's ``A_t = sum_k (γλ)^k δ_{t+k}`` summed forwards to the episode's end (``ends``:
    1 where step t ended an episode) or the rollout's, ``δ`` with ``V = 0`` past an end."""
    n = len(rewards)
    following = [*values[1:], last_value]
    deltas = [rewards[t] + gamma * following[t] * (1 - ends[t]) - values[t] for t in range(n)]
    out = []
    for t in range(n):
        total, k = 0.0, 0
        while t + k < n:
            total += (gamma * lam) ** k * deltas[t + k]
            if ends[t + k]:
                break
            k += 1
        out.append(total)
    return np.array(out)


def test_gae_sums_discounted_td_errors_within_each_episode():
    rewards, values = np.array([1.0, 0.0, 2.0, 1.0]), np.array([0.5, 0.2, -0.1, 0.3])
    ends = np.array([0, 1, 0, 0])  # step 1 ends an episode; step 2 starts one
    starts = np.array([1.0, 0.0, 1.0, 0.0])
    advantages, returns = gae(
        rewards[:, None], values[:, None], starts[:, None], np.array([0.7]), np.zeros(1), 0.9, 0.8
    )
    expected = forward_gae(rewards, values, ends, 0.7, 0.9, 0.8)
    np.testing.assert_allclose(advantages[:, 0], expected, rtol=1e-12)
    np.testing.assert_allclose(returns[:, 0], expected + values, rtol=1e-12)
    assert advantages[1, 0] == pytest.approx(0.0 - 0.2)  # the episode's last step: δ alone


def test_the_combined_advantage_standardises_the_reward_and_centres_the_cost():
    a_r, a_c = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 3.0])
    standard = np.array([-1.0, 0.0, 1.0]) * math.sqrt(1.5)  # population std sqrt(2/3)
    expected = (standard - 0.5 * np.array([-1.0, -1.0, 2.0])) / 1.5
    np.testing.assert_allclose(combined_advantage(a_r, a_c, 0.5), expected, rtol=1e-7)
    # the reward advantage's scale drops out; the cost advantage's does not
    np.testing.assert_allclose(
        combined_advantage(7 * a_r, a_c, 0.5), combined_advantage(a_r, a_c, 0.5), rtol=1e-7
    )
    assert not np.allclose(combined_advantage(a_r, 2 * a_c, 0.5), combined_advantage(a_r, a_c, 0.5))
    np.testing.assert_allclose(combined_advantage(a_r, a_c, 0.0), standard, rtol=1e-7)


def omnisafe_lambdas(gaps, lr, init):
    """λ after each step of OmniSafe's update: torch's Adam on ``-λ (Ĵ_c - d)``, clamped >= 0."""
    lam = torch.nn.Parameter(torch.as_tensor(init, dtype=torch.float64))
    optimiser = torch.optim.Adam([lam], lr=lr)
    out = []
    for gap in gaps:
        optimiser.zero_grad()
        (-lam * gap).backward()
        optimiser.step()
        lam.data.clamp_(0.0)
        out.append(lam.item())
    return out


def test_the_multiplier_is_torchs_adam_on_omnisafes_lambda_loss():
    gaps = [5.0, 12.0, -3.0, *[-40.0] * 6, 2.0]
    m = LagrangeMultiplier(cost_limit=10.0, lr=0.05, value=0.001)
    ours = [m.update([10.0 + gap]) for gap in gaps]
    np.testing.assert_allclose(ours, omnisafe_lambdas(gaps, 0.05, 0.001), rtol=1e-6, atol=1e-9)
    assert min(ours) == 0.0  # projected


class Witness(BaseCallback):
    """What the envs handed PPO at each step, and each ended episode's cost (from Monitor)."""

    def __init__(self):
        super().__init__()
        self.costs, self.dones, self.truncated, self.episodes = [], [], [], []

    def _on_step(self):
        infos = self.locals["infos"]
        self.costs.append([info["cost"] for info in infos])
        self.dones.append(self.locals["dones"].copy())
        self.truncated.append([info.get("TimeLimit.truncated", False) for info in infos])
        self.episodes += [
            (self.num_timesteps, i["episode"]["cost"]) for i in infos if "episode" in i
        ]
        return True


class Probe(PPOLagrangian):
    """Keeps, at each update, the rollout as PPO left it and the advantage that replaced it."""

    def prepare_advantages(self, multiplier):
        b = self.rollout_buffer
        self.seen = {
            "rewards": b.rewards.copy(),
            "values": b.values.copy(),
            "starts": b.episode_starts.copy(),
            "reward_advantages": b.advantages.copy(),
            "last_values": self.policy.predict_values(
                torch.as_tensor(self._last_obs, dtype=torch.float32)
            )
            .detach()
            .numpy()[:, 0],
            "last_dones": self._last_episode_starts.astype(float),
            "last_obs": self._last_obs.copy(),
            "multiplier": multiplier,
        }
        result = super().prepare_advantages(multiplier)
        self.seen["combined"] = b.advantages.copy()
        return result


def lagrangian_model(cls=PPOLagrangian, n_envs=2, time_limit=2.5, **kwargs):
    venv = DummyVecEnv([lambda: make_env("none", "track", time_limit=time_limit)] * n_envs)
    venv.seed(3)
    return cls("MlpPolicy", venv, seed=3, **{**SMALL, "cost_limit": 5.0, **kwargs})


def test_the_rollout_advantages_are_omnisafes_on_what_the_envs_returned():
    model = lagrangian_model(Probe)
    head = model.cost_critic[-1]
    torch.nn.init.zeros_(head.weight)
    torch.nn.init.constant_(head.bias, 0.4)  # V_c = 0.4 everywhere: truncations bootstrap it
    witness = Witness()
    model.learn(total_timesteps=256, callback=witness)  # one rollout of 128 steps x 2 envs
    seen = model.seen
    # the reward side: our GAE on what PPO stored reproduces PPO's own advantages
    ours, _ = gae(
        seen["rewards"],
        seen["values"],
        seen["starts"],
        seen["last_values"],
        seen["last_dones"],
        model.gamma,
        model.gae_lambda,
    )
    np.testing.assert_allclose(ours, seen["reward_advantages"], rtol=1e-4, atol=1e-5)
    # the cost side, from the costs the envs returned, summed forwards episode by episode
    costs, dones = np.array(witness.costs[-128:]), np.array(witness.dones[-128:], float)
    truncated = np.array(witness.truncated[-128:])
    assert costs.sum() > 0 and truncated.any()  # the untrained car leaves the lane; time limits
    gamma, lam = model.gamma, model.gae_lambda
    cost_advantages = np.stack(
        [
            forward_gae(
                costs[:, e] + gamma * 0.4 * truncated[:, e],
                np.full(128, 0.4),
                dones[:, e],
                0.4,
                gamma,
                lam,
            )
            for e in range(2)
        ],
        axis=1,
    )
    expected = combined_advantage(seen["reward_advantages"], cost_advantages, seen["multiplier"])
    np.testing.assert_allclose(seen["combined"], expected, rtol=1e-4, atol=1e-5)
    assert seen["multiplier"] == model.multiplier_curve[0][1] > 0.001  # stepped before the update


class Observations(BaseCallback):
    """Each step's observations before it, dones, truncations and last observations."""

    def __init__(self):
        super().__init__()
        self.rows = []

    def _on_step(self):
        infos = self.locals["infos"]
        self.rows.append(
            (
                self.locals["obs_tensor"].numpy().copy(),  # what the step acted on
                [info["cost"] for info in infos],
                self.locals["dones"].copy(),
                [info.get("TimeLimit.truncated", False) for info in infos],
                [info.get("terminal_observation") for info in infos],
            )
        )
        return True


class CriticProbe(Probe):
    """Also keeps the cost critic as it was when the advantages were made."""

    def prepare_advantages(self, multiplier):
        self.critic_then = copy.deepcopy(self.cost_critic)
        return super().prepare_advantages(multiplier)


def test_the_cost_critic_is_read_on_each_steps_own_observation():
    """A random (untrained) V_c: the cost advantage rebuilt step by step from the observation
    each step acted on, the terminal observation of a truncation and the rollout's last one."""
    model = lagrangian_model(CriticProbe)
    seen = Observations()
    model.learn(total_timesteps=256, callback=seen)

    def v(obs):
        batch = torch.as_tensor(np.asarray(obs, np.float32).reshape(1, -1))
        return model.critic_then(batch).detach().numpy()[0, 0]

    gamma, lam, n = model.gamma, model.gae_lambda, 128
    expected = np.zeros((n, 2))
    for env in range(2):
        running = 0.0
        for t in reversed(range(n)):
            obs, costs, dones, truncated, last = seen.rows[t]
            cost = costs[env] + (gamma * v(last[env]) if dones[env] and truncated[env] else 0.0)
            following = model.seen["last_obs"][env] if t == n - 1 else seen.rows[t + 1][0][env]
            live = 0.0 if dones[env] else 1.0
            delta = cost + gamma * v(following) * live - v(obs[env])
            running = delta + gamma * lam * live * running
            expected[t, env] = running
    truncations = sum(bool(d[e] and tr[e]) for _, _, d, tr, _ in seen.rows for e in range(2))
    assert truncations >= 4  # 2.5 s episodes: the bootstrap is exercised
    combined = combined_advantage(
        model.seen["reward_advantages"], expected, model.seen["multiplier"]
    )
    np.testing.assert_allclose(model.seen["combined"], combined, rtol=1e-4, atol=1e-5)


def test_lambda_steps_once_a_rollout_on_the_window_of_the_last_episodes():
    model = lagrangian_model(cost_window=5, lagrangian_lr=0.05, n_envs=1, time_limit=1.0)
    witness = Witness()
    model.learn(total_timesteps=4 * 128, callback=witness)
    expected, lam = [], LagrangeMultiplier(5.0, 0.05, value=0.001)
    for end, _ in model.multiplier_curve:
        window = [cost for t, cost in witness.episodes if t <= end][-5:]
        expected.append(lam.update(window))
    assert [t for t, _ in model.multiplier_curve] == [128, 256, 384, 512]
    np.testing.assert_allclose([v for _, v in model.multiplier_curve], expected, rtol=1e-9)
    assert list(model.episode_costs) == [c for _, c in witness.episodes][-5:]
    assert len(witness.episodes) > 10  # 20-step episodes: the window slides


def test_the_cost_critic_learns_its_targets():
    model = lagrangian_model()
    size = model.observation_space.shape[0]
    observations = np.random.default_rng(1).normal(size=(256, size)).astype(np.float32)
    model.set_logger(Logger(folder=None, output_formats=[]))  # learn() would set one
    targets = 3.0 + observations[:, 0]
    before = np.mean((model.cost_values(observations) - targets) ** 2)
    model.lr_schedule = lambda _: 1e-2
    for _ in range(10):
        model.fit_cost_critic(observations, targets)
    after = np.mean((model.cost_values(observations) - targets) ** 2)
    assert after < 0.1 * before


def test_a_trained_run_records_the_variant_and_loads_as_ppo_lagrangian(tmp_path):
    train(tmp_path, task="track", timesteps=256, cost_limit=2.0, hyperparameters=SMALL, seed=1)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["lagrangian"] == "ppo-lag" and run["cost_limit"] == 2.0
    assert [t for t, _ in run["lagrange_multiplier_curve"]] == [128, 256]
    policy = load(tmp_path)
    assert isinstance(policy.model, PPOLagrangian)
    assert policy.model.multiplier.value == run["lagrange_multiplier_curve"][-1][1]
    again = PPOLagrangian.load(tmp_path / "model.zip")
    obs = np.zeros((3, *again.observation_space.shape), np.float32)
    np.testing.assert_array_equal(again.cost_values(obs), policy.model.cost_values(obs))
    named = run_name("track", "none", 1, cost_limit=2.0, lagrangian="ppo-lag")
    assert named == "track_none_d2_ppolag_s1"
    assert run_name("track", "none", 1, cost_limit=2.0, lagrangian="shaped") == "track_none_d2_s1"
    assert algorithms.recorded_lagrangian({"cost_limit": 2.0}) == "shaped"  # an older record
    assert algorithms.recorded_lagrangian({"cost_limit": None, "lagrangian": None}) is None


def test_bad_settings_are_refused_by_name(tmp_path):
    with pytest.raises(ValueError, match="normalize_advantage=True: PPO-Lagrangian"):
        lagrangian_model(normalize_advantage=True)
    with pytest.raises(ValueError, match="cost_window=0"):
        lagrangian_model(cost_window=0)
    with pytest.raises(ValueError, match=r"lagrangian_init=-1"):
        lagrangian_model(lagrangian_init=-1)
    with pytest.raises(ValueError, match="cost_limit=-1"):
        lagrangian_model(cost_limit=-1)
    with pytest.raises(ValueError, match="lagrangian='rcpo'"):
        train(tmp_path / "a", cost_limit=1.0, lagrangian="rcpo")
    with pytest.raises(ValueError, match="normalize_advantage=True: lagrangian 'ppo-lag'"):
        train(tmp_path / "b", cost_limit=1.0, hyperparameters={"normalize_advantage": True})
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    with pytest.raises(ValueError, match="needs PPO, not sac"):
        algorithms.model_class("sac", "ppo-lag")
    bare = PPOLagrangian("MlpPolicy", gym.make("CartPole-v1"), n_steps=8, batch_size=8)
    with pytest.raises(KeyError, match=r"needs info\['cost'\] at every step"):
        bare.learn(8)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--lagrangian", "shaped"], "--lagrangian needs --cost-limit"),
        (["--cost-limit", "2", "--lagrangian", "rcpo"], "invalid choice: 'rcpo'"),
        (
            ["--cost-limit", "2", "--set", "normalize_advantage=true"],
            "normalize_advantage=True: lagrangian 'ppo-lag'",
        ),
    ],
)
def test_the_train_command_refuses_a_variant_it_cannot_train(argv, message):
    result = subprocess.run(
        [sys.executable, "-m", "agents.train", *argv], cwd=ROOT, capture_output=True, text=True
    )
    assert result.returncode == 2 and message in result.stderr


def test_the_run_records_its_own_settings_and_builds_what_it_trains(tmp_path):
    from agents.experiments import trials

    arch = {
        **SMALL,
        "policy_kwargs": {"net_arch": {"pi": [8]}},
    }  # no "vf": PPO's value net is linear
    train(tmp_path, task="track", timesteps=128, cost_limit=2.0, hyperparameters=arch)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["ppo_lagrangian"] == {
        "cost_window": 50,
        "lagrangian_init": 0.001,
        "critic_norm_coef": 0.001,
    }
    trial = trials.Trial(cost_limit=2.0, timesteps=64)
    assert trial.settings()["ppo_lagrangian"] == run["ppo_lagrangian"]
    assert trials.Trial(cost_limit=2.0, lagrangian="shaped").settings()["ppo_lagrangian"] is None
    with pytest.raises(ValueError, match="ppo refuses its hyperparameters"):
        train(tmp_path / "bad", task="track", cost_limit=2.0, hyperparameters={"n_steps": 0})
    assert not (tmp_path / "bad").exists()  # refused before its folder was made
