"""A policy from plain weights: the network by hand, one observation and a batch, bad files."""

import math

import numpy as np
import pytest

from agents.controllers.mlp import MLPPolicy


def write(path, **arrays):
    np.savez(path, **arrays)
    return path


def test_the_policy_is_the_network_clipped_and_scaled_to_the_steering_limit(tmp_path):
    rng = np.random.default_rng(0)
    w0, b0, w1, b1 = rng.normal(size=(4, 3)), rng.normal(size=4), rng.normal(size=(1, 4)), [0.3]
    path = write(tmp_path / "p.npz", weight_0=w0, bias_0=b0, weight_1=w1, bias_1=b1)
    policy = MLPPolicy(path, delta_max=math.radians(30))
    obs = rng.normal(size=(6, 3))
    by_hand = np.clip(np.tanh(obs @ w0.T + b0) @ w1.T + b1, -1, 1) * math.tan(math.radians(30))
    batch, state = policy.predict(obs, state="s")
    np.testing.assert_allclose(batch, by_hand, rtol=1e-6)
    assert batch.dtype == np.float32 and batch.shape == (6, 1) and state == "s"
    one, _ = policy.predict(obs[2])
    assert one.shape == (1,) and one[0] == pytest.approx(by_hand[2, 0], rel=1e-6)
    relu = MLPPolicy(
        write(tmp_path / "r.npz", activation="relu", weight_0=w0, bias_0=b0, weight_1=w1, bias_1=b1)
    )
    expected = np.clip(np.maximum(obs @ w0.T + b0, 0) @ w1.T + b1, -1, 1) * relu.u_max
    np.testing.assert_allclose(relu.predict(obs)[0], expected, rtol=1e-6)


def test_a_file_that_is_not_a_policy_is_refused_by_name(tmp_path):
    w = np.zeros((1, 3))
    with pytest.raises(FileNotFoundError, match="no such policy file"):
        MLPPolicy(tmp_path / "none.npz")
    with pytest.raises(ValueError, match="activation 'sigmoid' is not one of"):
        MLPPolicy(write(tmp_path / "a.npz", activation="sigmoid", weight_0=w, bias_0=[0.0]))
    with pytest.raises(ValueError, match="layer 'bias_0' is missing"):
        MLPPolicy(write(tmp_path / "b.npz", weight_0=w))
    with pytest.raises(ValueError, match="do not chain to one action"):
        MLPPolicy(
            write(
                tmp_path / "c.npz",
                weight_0=np.zeros((4, 3)),
                bias_0=np.zeros(4),
                weight_1=np.zeros((1, 5)),
                bias_1=[0.0],
            )
        )
    with pytest.raises(ValueError, match="do not chain to one action"):
        MLPPolicy(write(tmp_path / "d.npz", activation="tanh"))
