"""LaneKeepLag-v0, a Gymnasium env for lane keeping under steering lag, and its pure math.

Importing the package registers ``LaneKeepLag-v0``;
``gymnasium.make("lanekeep_env:LaneKeepLag-v0")`` imports it for you.
Only gymnasium and numpy are imported here.
"""

from gymnasium.envs.registration import register, registry

from lanekeep_env.env import LaneKeepLagEnv
from lanekeep_env.params import Params

__all__ = ["LaneKeepLagEnv", "Params"]

ENV_ID = "LaneKeepLag-v0"

if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="lanekeep_env.env:LaneKeepLagEnv",
        vector_entry_point="lanekeep_env.vector:LaneKeepLagVectorEnv",
    )
