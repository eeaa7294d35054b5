"""Controllers of one's own, imported by the tests as ``module:Class``."""

import numpy as np

from agents.controllers.linear import LinearController


class PredictOnlyLinear:
    """The nominal controller (4) behind ``predict`` alone: no pure command to compile."""

    def __init__(self):
        self.law = LinearController()

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return self.law.predict(observation, state, episode_start, deterministic)


class HalfLock:
    """Half of full lock, read from the env it is built with."""

    def __init__(self, env):
        self.u = 0.5 * env.unwrapped.settings.u_max

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.full((*np.shape(observation)[:-1], 1), self.u, dtype=np.float32), state


class SeededNoise:
    """Small random commands from the cell's seed."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        draws = self.rng.uniform(-0.05, 0.05, (*np.shape(observation)[:-1], 1))
        return draws.astype(np.float32), state


class NoPredict:
    def act(self, observation):
        return 0.0


class NeedsGain:
    def __init__(self, gain):
        self.gain = gain

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros((*np.shape(observation)[:-1], 1), dtype=np.float32), state


class StraightTrained(PredictOnlyLinear):
    """A policy with the ``run.json`` record of one trained on the straight road."""

    def __init__(self):
        super().__init__()
        self.run = {"task": "center", "filter": "none", "env_kwargs": {"dt": 0.01}}
