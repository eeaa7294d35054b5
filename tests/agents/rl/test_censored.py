"""Learning from the corrected action: where relabelling goes wrong, and the censored likelihood."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.rl.censored import (
    CUT_FROM_ABOVE,
    CUT_FROM_BELOW,
    SAMPLED,
    SINGULAR,
    CensoredActionCallback,
    CensoredPolicy,
    CensoredRolloutBuffer,
    censored_log_prob,
)
from agents.rl.ppo import PPO_SETTINGS, make_env
from agents.rl.runs import run_name

ROOT = Path(__file__).resolve().parents[3]

LO, HI = -0.3, 0.2  # the filter's interval, in PPO's units


def executed(samples):
    """The command a filter with the interval [LO, HI] sends for each sample."""
    return np.clip(samples, LO, HI)


def log_likelihood(mean, std, samples, censored):
    """The log-probability each estimator gives the executed command, with its gradient."""
    sent = torch.as_tensor(executed(samples))
    side = torch.where(sent >= HI, CUT_FROM_ABOVE, torch.where(sent <= LO, CUT_FROM_BELOW, 0.0))
    if censored:
        return censored_log_prob(mean, std.expand_as(sent), sent, side)
    return torch.distributions.Normal(mean, std).log_prob(sent)  # the relabelled density


def test_the_censored_log_prob_is_the_probability_of_what_was_executed():
    mean, std = torch.tensor([0.5, 0.5, 0.5, 0.0]), torch.tensor([0.4, 0.4, 0.4, 1.0])
    taken = torch.tensor([0.2, -0.3, 0.1, 0.7])
    side = torch.tensor([CUT_FROM_ABOVE, CUT_FROM_BELOW, SAMPLED, SINGULAR])
    p = censored_log_prob(mean, std, taken, side).exp().numpy()
    upper = 0.5 * math.erfc((0.2 - 0.5) / (0.4 * math.sqrt(2)))  # P(a >= 0.2)
    lower = 0.5 * math.erfc((0.5 + 0.3) / (0.4 * math.sqrt(2)))  # P(a <= -0.3)
    density = math.exp(-0.5 * ((0.1 - 0.5) / 0.4) ** 2) / (0.4 * math.sqrt(2 * math.pi))
    np.testing.assert_allclose(p, [upper, lower, density, 1.0], rtol=1e-6)
    samples = np.random.default_rng(0).normal(0.5, 0.4, 400_000)
    assert np.mean(executed(samples) == HI) == pytest.approx(upper, abs=3e-3)


def test_where_the_mean_lies_beyond_the_bound_relabelling_pulls_the_wrong_way():
    mean = torch.tensor(0.5, requires_grad=True)  # the policy asks for more than HI allows
    std = torch.tensor(0.4)
    relabelled = torch.distributions.Normal(mean, std).log_prob(torch.tensor(HI))
    (d_relabelled,) = torch.autograd.grad(relabelled, mean)
    censored = censored_log_prob(mean, std, torch.tensor(HI), torch.tensor(CUT_FROM_ABOVE))
    (d_censored,) = torch.autograd.grad(censored, mean)
    # raising the mean makes the car execute HI more often, yet lowers the density at HI
    assert d_censored > 0 > d_relabelled
    # so with a negative advantage, relabelling raises the mean: deeper into what is cut


@pytest.mark.parametrize("mu", [0.5, -0.1])
def test_the_censored_score_is_an_unbiased_gradient_and_the_relabelled_one_is_not(mu):
    """∇_μ E[f(executed)] by the score of each likelihood, against the gradient of the
    exact expectation (quadrature); f rewards executing a command near 0.1."""
    std, n = 0.4, 400_000
    noise = np.random.default_rng(1).normal(size=n)

    def value(m):  # E[f(clip(a, LO, HI))], a ~ N(m, std^2), by quadrature on a fine grid
        grid = np.linspace(m - 8 * std, m + 8 * std, 200_001)
        weights = np.exp(-0.5 * ((grid - m) / std) ** 2) / (std * math.sqrt(2 * math.pi))
        return np.trapezoid(-((executed(grid) - 0.1) ** 2) * weights, grid)

    true = (value(mu + 1e-4) - value(mu - 1e-4)) / 2e-4
    samples = mu + std * noise
    f = torch.as_tensor(-((executed(samples) - 0.1) ** 2))
    for censored, within in ((True, True), (False, False)):
        means = torch.full((n,), mu, dtype=torch.float64, requires_grad=True)  # one per sample
        logp = log_likelihood(means, torch.tensor(std, dtype=torch.float64), samples, censored)
        (terms,) = torch.autograd.grad((f * logp).sum(), means)  # f_i d log p_i / d mu
        estimate, standard_error = terms.mean().item(), terms.std().item() / math.sqrt(n)
        assert (abs(estimate - true) < 3 * standard_error) == within, (estimate, true)
        assert within or abs(estimate - true) > 5 * standard_error


class StoredActions(BaseCallback):
    """Runs after CensoredActionCallback: the buffer against what the filter reported."""

    def __init__(self):
        super().__init__()
        self.steps, self.checked = [], {SAMPLED: 0, CUT_FROM_ABOVE: 0, CUT_FROM_BELOW: 0}
        self.saturated = self.batches = 0

    def _on_step(self):
        self.steps.append((self.locals["actions"][:, 0].copy(), list(self.locals["infos"])))
        return True

    def _on_rollout_end(self):
        buffer = self.model.rollout_buffer
        for t, (sampled, infos) in enumerate(self.steps):
            for e, info in enumerate(infos):
                side, stored = buffer.sides[t, e], buffer.actions[t, e, 0]
                if info["singular"]:
                    assert side == SINGULAR
                elif info["filter_active"]:
                    cut = (
                        CUT_FROM_ABOVE if info["u_nominal"] > info["u_filtered"] else CUT_FROM_BELOW
                    )
                    assert side == cut and stored == pytest.approx(info["u_filtered"], rel=1e-6)
                elif abs(sampled[e]) >= 1:  # stable-baselines3 clipped it: executed ±u_max
                    cut = CUT_FROM_ABOVE if sampled[e] > 0 else CUT_FROM_BELOW
                    assert side == cut and stored == np.sign(sampled[e])
                    self.saturated += 1
                else:
                    assert side == SAMPLED and stored == sampled[e]
                self.checked[float(side)] = self.checked.get(float(side), 0) + 1
        n = buffer.buffer_size * buffer.n_envs
        obs = torch.as_tensor(buffer.observations.reshape(n, -1))
        distribution = self.model.policy.get_distribution(obs).distribution
        expected = censored_log_prob(
            distribution.mean[:, 0],
            distribution.stddev[:, 0],
            torch.as_tensor(buffer.actions.reshape(n)),
            torch.as_tensor(buffer.sides.reshape(n)),
        )
        np.testing.assert_allclose(buffer.log_probs.ravel(), expected.detach().numpy(), rtol=1e-5)
        for batch in buffer.get(64):  # the minibatches PPO's update reads, flattened
            _, log_prob, _ = self.model.policy.evaluate_actions(batch.observations, batch.actions)
            np.testing.assert_allclose(log_prob.detach(), batch.old_log_prob, rtol=1e-5, atol=1e-6)
            self.batches += 1
        self.steps = []


def test_ppo_stores_the_command_sent_with_its_side_and_its_censored_log_prob():
    venv = DummyVecEnv([lambda: make_env("lccbf", "track")] * 3)
    model = PPO(
        CensoredPolicy,
        venv,
        seed=0,
        rollout_buffer_class=CensoredRolloutBuffer,
        **{**PPO_SETTINGS, "policy_kwargs": {"net_arch": [64, 64]}},
    )
    check = StoredActions()
    model.learn(total_timesteps=2048, callback=CallbackList([CensoredActionCallback(1.0), check]))
    assert check.checked[CUT_FROM_ABOVE] > 50 and check.checked[CUT_FROM_BELOW] > 50
    assert check.checked[SAMPLED] > 50 and check.saturated > 10 and check.batches > 40


def test_the_censored_callback_needs_its_buffer():
    model = PPO("MlpPolicy", DummyVecEnv([lambda: make_env("lccbf", "track")]), n_steps=64)
    with pytest.raises(TypeError, match="needs PPO with a CensoredRolloutBuffer"):
        model.learn(64, callback=CensoredActionCallback(1.0))


def test_a_censored_run_is_named_recorded_and_loads(tmp_path):
    from agents.rl.policy import load
    from agents.rl.ppo import train

    small = {"n_steps": 128, "batch_size": 64, "n_epochs": 2}
    train(
        tmp_path,
        filter="lccbf",
        task="track",
        timesteps=128,
        censored_actions=True,
        hyperparameters=small,
    )
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["censored_actions"] is True and run["corrected_actions"] is False
    policy = load(tmp_path)
    assert isinstance(policy.model.policy, CensoredPolicy)
    action, _ = policy.predict(np.zeros(policy.model.observation_space.shape, np.float32))
    assert action.shape == (1,)
    assert run_name("track", "lccbf", 0, censored_actions=True) == "track_lccbf_censored_s0"


def test_censored_actions_are_refused_where_they_mean_nothing(tmp_path):
    from agents.rl.ppo import train

    with pytest.raises(ValueError, match=r"censored_actions=True: need a filter"):
        train(tmp_path / "a", filter="none", censored_actions=True)
    with pytest.raises(ValueError, match="one or the other, not both"):
        train(tmp_path / "b", filter="lccbf", corrected_actions=True, censored_actions=True)
    with pytest.raises(ValueError, match="censored_actions needs PPO"):
        train(tmp_path / "c", filter="lccbf", algorithm="sac", censored_actions=True)
    assert not any(tmp_path.iterdir())
    result = subprocess.run(
        [sys.executable, "-m", "agents.train", "--censored-actions"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "--censored-actions needs a --filter" in result.stderr


def test_the_sweep_crosses_the_ways_of_learning_from_the_correction():
    pytest.importorskip("ray")
    from agents.experiments import sweep

    argv = ["--filters", "lccbf", "--seeds", "0", "--corrected-actions", "off", "on"]
    args = sweep.parse_args([*argv, "--censored-actions", "off", "on"])
    names = sorted(t.name for t in sweep.grid(args))
    assert names == [
        "track_lccbf_xi0.3_censored_s0",
        "track_lccbf_xi0.3_corrected_s0",
        "track_lccbf_xi0.3_s0",
    ]


def test_censored_actions_beside_the_intervention_penalty_are_refused(tmp_path):
    from agents.rl.ppo import train

    with pytest.raises(ValueError, match=r"intervention_penalty=1.0: the penalty depends on"):
        train(tmp_path / "a", filter="lccbf", censored_actions=True, intervention_penalty=1.0)
    assert not any(tmp_path.iterdir())
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "agents.train",
            "--filter",
            "lccbf",
            "--censored-actions",
            "--intervention-penalty",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "censored likelihood does not see" in result.stderr
    with pytest.raises(ValueError, match="CensoredPolicy takes one action dimension"):
        import gymnasium as gym

        box = gym.spaces.Box(-1, 1, (2,))
        CensoredPolicy(box, box, lambda _: 1e-3)
