"""The flat module paths of lanekeep-lag before its subpackages (``lanekeep_env.env``,
``lanekeep_env.roads``, ``agents.ppo``, ...), kept as aliases of their new homes.

``import lanekeep_env.env`` (or ``from agents.ppo import train``) gives the very module object of
the new path, so that code, pickles and saved env specs written for the old paths keep working.
New code imports the new paths; ``lanekeep_env.road``, ``lanekeep_env.plant`` and
``agents.evaluation`` are packages that re-export what their old modules held.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

MOVED = {
    "lanekeep_env.params": "lanekeep_env.core.params",
    "lanekeep_env.checks": "lanekeep_env.core.checks",
    "lanekeep_env.ops": "lanekeep_env.core.ops",
    "lanekeep_env.scenario": "lanekeep_env.core.scenario",
    "lanekeep_env.roads": "lanekeep_env.road.named",
    "lanekeep_env.dynamics": "lanekeep_env.model.dynamics",
    "lanekeep_env.lane": "lanekeep_env.model.lane",
    "lanekeep_env.barriers": "lanekeep_env.model.barriers",
    "lanekeep_env.safety": "lanekeep_env.model.safety",
    "lanekeep_env.design": "lanekeep_env.model.design",
    "lanekeep_env.curved": "lanekeep_env.model.curved",
    "lanekeep_env.vehicle": "lanekeep_env.model.vehicle",
    "lanekeep_env.plant.vehicle": "lanekeep_env.model.vehicle",
    "lanekeep_env.motion": "lanekeep_env.plant.motion",
    "lanekeep_env.fleet": "lanekeep_env.plant.fleet",
    "lanekeep_env.course": "lanekeep_env.envs.course",
    "lanekeep_env.env": "lanekeep_env.envs.env",
    "lanekeep_env.vector": "lanekeep_env.envs.vector",
    "lanekeep_env.records": "lanekeep_env.envs.records",
    "lanekeep_env.rendering": "lanekeep_env.envs.rendering",
    "agents.extras": "lanekeep_env.core.extras",
    "agents.linear": "agents.controllers.linear",
    "agents.scripted": "agents.controllers.scripted",
    "agents.rollout": "agents.controllers.rollout",
    "agents.ppo": "agents.rl.ppo",
    "agents.callbacks": "agents.rl.callbacks",
    "agents.safe_rl": "agents.rl.safe_rl",
    "agents.runs": "agents.rl.runs",
    "agents.tasks": "agents.rl.tasks",
    "agents.cells": "agents.evaluation.cells",
    "agents.fused": "agents.evaluation.fused",
    "agents.fused_rules": "agents.evaluation.fused_rules",
    "agents.statistics": "agents.evaluation.statistics",
    "agents.trials": "agents.experiments.trials",
    "agents.distributed": "agents.experiments.distributed",
}
"""Old module path -> the module that holds it now."""


class _AliasLoader(importlib.abc.Loader):
    """Loads an old path as the module of its new one (already imported, or imported now)."""

    def __init__(self, target: str) -> None:
        self.target = target

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.target)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the new module ran when it was imported."""


class AliasFinder(importlib.abc.MetaPathFinder):
    """Finds the old paths of :data:`MOVED`, and nothing else."""

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(MOVED[fullname]))


def install() -> None:
    """Put the finder on ``sys.meta_path`` once."""
    if not any(isinstance(finder, AliasFinder) for finder in sys.meta_path):
        sys.meta_path.append(AliasFinder())
