"""LaneKeepLag-v0, a Gymnasium env for lane keeping under steering lag, and its pure math.

Importing the package registers ``LaneKeepLag-v0`` (a straight road) and ``LaneKeepLagRoad-v0``
(random curved roads, with the curvature ahead in the observation);
``gymnasium.make("lanekeep_env:LaneKeepLag-v0")`` imports it for you.
Only gymnasium and numpy are imported here.
"""

from gymnasium.envs.registration import register, registry

from lanekeep_env import aliases

aliases.install()  # the flat module paths of earlier versions, before anything imports them

from lanekeep_env.core.params import Params  # noqa: E402
from lanekeep_env.envs.course import ROAD_PREVIEW  # noqa: E402
from lanekeep_env.envs.env import LaneKeepLagEnv  # noqa: E402

__all__ = ["LaneKeepLagEnv", "Params"]

ENV_ID = "LaneKeepLag-v0"
ROAD_ENV_ID = "LaneKeepLagRoad-v0"

_ROAD_KWARGS = {"road": "random", "curvature_preview": ROAD_PREVIEW}
for _id, _kwargs in ((ENV_ID, {}), (ROAD_ENV_ID, _ROAD_KWARGS)):
    if _id not in registry:
        register(
            id=_id,
            entry_point="lanekeep_env.envs.env:LaneKeepLagEnv",
            vector_entry_point="lanekeep_env.envs.vector:LaneKeepLagVectorEnv",
            kwargs=_kwargs,
        )
