"""Tasks for a learned nominal policy: ``center`` (the paper's) and ``track`` (a moving reference).

``center`` is LaneKeepLag-v0 itself: hold the lane centre from a random initial state.

``track`` asks the car to follow a lateral reference ``y_ref(t)``: a new target offset every
``SEGMENT`` seconds, reached by a smooth lane change over ``RAMP`` seconds. Targets are drawn
uniformly from ``±TARGET_RANGE``; the box stays in the lane only while ``|y_R| <= y_max - w/2``
(0.85 m at Table I), so about half the targets lie where the car cannot safely go. The reward is
for tracking and comfort, ``1 - min(((y_R - y_ref) / y_max)^2, 1) - min(steer + rate, 1)`` with
the env's comfort penalties, so it tempts the policy out of the lane. The observation appends
the tracking errors ``y_ref(t) - y_R`` and ``y_ref(t + PREVIEW) - y_R`` to the env's (after the
road's columns on a curved road with a curvature preview). Episodes do not end at
a violation (``terminate_on_violation=False``): ``info["cost"]`` counts them, as in safe RL.

The reference is a pure function of time and the drawn targets, for one env or a batch, and
`TrackTask` (one env) and `VectorTrackTask` (the vector env, in `agents.rl.vector_tasks`: this
module does not import the vector env, so that the single env's task runs where the vector env
cannot, e.g. under gymnasium 0.28 beside OmniSafe) both use it.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from lanekeep_env.core import ops
from lanekeep_env.envs.env import lane_keep_car

TASKS = ("center", "track")
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "center": {"dt": 0.05, "init_set": "lccbf"},
    "track": {"dt": 0.05, "init_set": "lccbf", "terminate_on_violation": False},
}
"""LaneKeepLag-v0's arguments for each task's training, under those a run gives."""
SEGMENT = 2.5  # s between target changes
RAMP = 1.5  # s of each lane change
TARGET_RANGE = 1.6  # m
PREVIEW = 1.0  # s


def reference(t: Any, targets: NDArray[np.float64]) -> Any:
    """``y_ref(t)`` for targets ``(K,)`` (t a float) or ``(N, K)`` (t an ``(N,)`` array):
    segment ``k`` ramps from target ``k-1`` to target ``k``."""
    last = targets.shape[-1] - 1
    if targets.ndim == 1:  # one env, every step: plain floats
        k = min(int(t // SEGMENT), last)
        previous, current = float(targets[max(k - 1, 0)]), float(targets[k])
    else:
        k = np.minimum((np.asarray(t) // SEGMENT).astype(np.int64), last)
        rows = np.arange(len(targets))
        previous, current = targets[rows, np.maximum(k - 1, 0)], targets[rows, k]
    s = ops.clip((t - k * SEGMENT) / RAMP, 0.0, 1.0)
    return previous + (current - previous) * s * s * (3.0 - 2.0 * s)  # smoothstep


def draw_targets(rng: np.random.Generator, y0: Any, time_limit: float) -> NDArray[np.float64]:
    """Targets for episodes from ``y0``: the first is ``y0``, so the reference starts there."""
    y0 = np.asarray(y0, dtype=np.float64)
    count = math.ceil((time_limit + PREVIEW) / SEGMENT) + 1
    targets = rng.uniform(-TARGET_RANGE, TARGET_RANGE, size=(*y0.shape, count))
    targets[..., 0] = y0
    return targets


def tracking_observation(obs: NDArray, y_ref_now: Any, y_ref_next: Any) -> NDArray[np.float32]:
    """The env's observation, then ``y_ref(t) - y_R`` and ``y_ref(t + PREVIEW) - y_R``, as
    float32: ``[y_R, psi, e, (the road's columns,) ...]``."""
    y = obs[..., 0]
    extra = np.stack([y_ref_now - y, y_ref_next - y], axis=-1)
    return np.concatenate([obs, extra], axis=-1).astype(np.float32)


def tracking_reward(y: Any, y_ref: Any, info: dict[str, Any], y_max: float) -> Any:
    # Each penalty is capped at 1, so that time spent off the road, or the jumps of a lag-free
    # car's steering, cannot swamp what the policy learns: the reward lies in [-1, 1].
    tracking = np.minimum(((y - y_ref) / y_max) ** 2, 1.0)
    comfort = np.minimum(info["reward_steer"] + info["reward_rate"], 1.0)
    return 1.0 - tracking - comfort


def tracking_space(inner: spaces.Space) -> spaces.Box:
    """Unbounded, the env's observation with the two tracking errors appended (the saved
    policies' space on a straight road)."""
    if not isinstance(inner, spaces.Box) or len(inner.shape) != 1:
        raise TypeError(f"the track task needs a flat Box observation, got {inner}")
    big = np.finfo(np.float32).max
    return spaces.Box(-big, big, shape=(inner.shape[0] + 2,), dtype=np.float32)


class TrackTask(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The ``track`` task on one LaneKeepLag env (any wrappers, a filter among them, inside)."""

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        self.car = lane_keep_car(env, "TrackTask")
        self.observation_space = tracking_space(env.observation_space)
        self.targets = np.zeros(1)

    def reset(self, **kwargs: Any) -> tuple[NDArray[np.float32], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.targets = draw_targets(self.car.np_random, self.car.state[0], self.car.time_limit)
        return self._observation(obs), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, _, terminated, truncated, info = self.env.step(action)
        y_ref = reference(self.car.steps * self.car.dt, self.targets)
        info["y_ref"] = y_ref
        info["tracking_error"] = abs(self.car.state[0] - y_ref)
        reward = float(tracking_reward(self.car.state[0], y_ref, info, self.car.params.y_max))
        return self._observation(obs), reward, terminated, truncated, info

    def _observation(self, obs: NDArray) -> NDArray[np.float32]:
        t = self.car.steps * self.car.dt
        return tracking_observation(
            obs, reference(t, self.targets), reference(t + PREVIEW, self.targets)
        )
