"""The controller of a cell, built where it runs (`agents.controllers.specs` checks it when the
cell is made and names it in its row).

A cell's ``controller`` is one of four things:

* a name of `agents.controllers.scripted.CONTROLLERS` (``linear``, ``random``, ``limit[:f]``,
  ``bangbang[:T]``), built for the cell's steering limit, control period and seed;
* a PPO model ``.zip`` (the ``rl`` extra), loaded by `agents.load`;
* ``"module:Class"``, a class of one's own (`agents.controllers.external`), built with no
  arguments, or with the cell's env and seed where its constructor names them;
* any object with stable-baselines3's ``predict(observation, state=None, episode_start=None,
  deterministic=True)``, run as it is. The cell pickles it (a Ray task ships it), and hashes and
  compares it as Python does (by identity, unless its class says otherwise).

The fused path runs a controller with the project's pure ``command(gains, step, y, psi)`` and
``gains`` (`agents.controllers.scripted`), whoever wrote it; every other one runs on the numpy
path.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

from agents.controllers import external
from agents.controllers.linear import LinearController
from agents.controllers.rollout import Policy
from agents.controllers.scripted import make_controller
from agents.controllers.specs import controller_name
from agents.evaluation import roads
from agents.evaluation.cells import Cell
from lanekeep_env.envs.course import ROAD_PREVIEW
from lanekeep_env.envs.env import LaneKeepLagEnv


def cell_policy(cell: Cell) -> Policy:
    """The cell's controller, built to run: a named one for the cell's car (the ``linear`` one
    observes a curved road and adds its feedforward), a class built, a model loaded."""
    controller = cell.controller
    if not isinstance(controller, str):
        policy: Policy = controller
        return policy
    if external.is_import_spec(controller):
        return external.build(external.import_class(controller), lambda: _env(cell), cell.seed)
    if controller.endswith(".zip"):
        from agents.rl.ppo import load  # the rl extra: imported only for a model file

        return load(controller)
    car = cell.car()
    policy = make_controller(controller, car.u_max, cell.dt, cell.seed)
    if isinstance(policy, LinearController) and car.course.curved:  # it sees the road
        p = car.params
        policy = LinearController(
            policy.P_y, policy.P_psi, observes_road=True, l=p.l, xi=p.xi, V=p.V
        )
    return policy


def _env(cell: Cell) -> LaneKeepLagEnv:
    """The env a class of one's own is built with: the cell's, with the curvature preview that
    a controller without an observation space of its own is given on a curved road."""
    preview = ROAD_PREVIEW if cell.car().course.curved else None
    return LaneKeepLagEnv(**cell.env_kwargs(preview=preview), init_set=cell.init_set)


def warn_unseen_road(cell: Cell, policy: Policy) -> None:
    """A UserWarning where a trained policy (one with its ``run.json`` as ``run``) was trained on
    a straight road and the cell's road is curved: it never saw curvature, and runs all the same."""
    run = getattr(policy, "run", None)
    if not isinstance(run, Mapping) or not cell.car().course.curved:
        return
    trained = run.get("env_kwargs", {}).get("road", "straight")
    if roads.is_curved(roads.cell_road(trained)):
        return
    warnings.warn(
        f"{controller_name(cell.controller)}: trained on road={roads.road_label(trained)!r}, "
        f"evaluated on road={roads.road_label(cell.road)!r}: it never saw curvature",
        UserWarning,
        stacklevel=3,
    )
