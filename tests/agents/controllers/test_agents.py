"""The nominal controller (4) and the rollout helper."""

import gymnasium as gym
import numpy as np
import pytest

from agents import LinearController
from agents.controllers.rollout import rollout
from wrappers import LCCBFFilter


def test_linear_controller_is_eq_4():
    ctrl = LinearController()
    assert (ctrl.P_y, ctrl.P_psi) == (0.007, 0.27)
    action, state = ctrl.predict(np.array([0.5, -0.1, 0.3], dtype=np.float32), deterministic=True)
    assert state is None
    assert action.shape == (1,) and action.dtype == np.float32
    assert action[0] == pytest.approx(-0.007 * 0.5 + 0.27 * 0.1)


def test_linear_controller_predicts_a_batch():
    obs = np.random.default_rng(0).normal(size=(7, 3))
    actions, _ = LinearController(P_y=0.1, P_psi=1.0).predict(obs)
    assert actions.shape == (7, 1)
    np.testing.assert_allclose(actions[:, 0], -0.1 * obs[:, 0] - obs[:, 1], rtol=1e-6)


def test_linear_controller_validates_gains():
    with pytest.raises(ValueError, match="P_y"):
        LinearController(P_y=float("nan"))


def test_rollout_records_an_episode():
    env = LCCBFFilter(gym.make("LaneKeepLag-v0", time_limit=1.0))
    traj = rollout(LinearController(), env, state=[0.0, 0.12, 0.0])
    assert traj.states.shape == (101, 3) and traj.u_sent.shape == (100,)
    np.testing.assert_array_equal(traj.states[0], [0.0, 0.12, 0.0])
    assert traj.times[-1] == pytest.approx(1.0)
    assert not traj.violated and not traj.singular
    assert np.isfinite(traj.barrier).all()
