"""Controllers of one's own, named ``"module:Class"``: imported, checked and built.

The class needs stable-baselines3's ``predict(observation, state=None, episode_start=None,
deterministic=True)``, returning ``(actions, state)``, as the scripted controllers have it
(`agents.controllers.scripted`). It is built with no arguments, or with those of
`BUILD_ARGUMENTS` that its constructor names: ``env``, the single env of the cell being
evaluated (`lanekeep_env.envs.env.LaneKeepLagEnv` with the cell's car, control period, steering
limit and road, without filter or task: its ``unwrapped.settings`` are the car's), and ``seed``,
the cell's seed. Any other argument without a default is an error, said when the cell is made.

The module is imported from ``sys.path``; where it is not found there, the current folder is
added to the end of ``sys.path`` and the import tried again (a script's ``sys.path`` holds its
own folder, not the one it was started from). A Ray worker imports it too: it must be importable
there.
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from collections.abc import Callable
from typing import Any

from agents.controllers.rollout import Policy
from agents.controllers.scripted import CONTROLLERS

BUILD_ARGUMENTS = ("env", "seed")
"""The constructor's arguments that the evaluation gives, where the constructor names them."""
_DOTTED = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*"
_IMPORT_SPEC = re.compile(rf"{_DOTTED}:{_DOTTED}")


def is_import_spec(spec: str) -> bool:
    """Whether ``spec`` reads ``module:Class``; a named controller's ``limit:0.5`` does not (the
    registry's names come first: a module called ``limit`` is not reached)."""
    return spec.partition(":")[0] not in CONTROLLERS and _IMPORT_SPEC.fullmatch(spec) is not None


def import_class(spec: str) -> type:
    """The class ``spec`` names, checked: it has ``predict`` and can be built (see the module).

    Raises:
        ValueError: no such module, or no such name in it.
        TypeError: the name is no class, has no ``predict``, or needs other arguments.
        ImportError: the module was found and fails to import something of its own.
    """
    module_name, _, qualname = spec.partition(":")
    target: Any = _import_module(module_name, spec)
    for part in qualname.split("."):
        if not hasattr(target, part):
            raise ValueError(f"controller={spec!r}: module {module_name!r} has no {qualname!r}")
        target = getattr(target, part)
    if not isinstance(target, type):
        raise TypeError(f"controller={spec!r}: {qualname} is no class")
    if not callable(getattr(target, "predict", None)):
        raise TypeError(
            f"controller={spec!r}: class {qualname} has no predict(observation, "
            "deterministic=...), stable-baselines3's interface"
        )
    needed = _needed_arguments(target)
    if needed:
        raise TypeError(
            f"controller={spec!r}: {qualname}() is built with no arguments, or with "
            f"{' and '.join(BUILD_ARGUMENTS)} where it names them; it also needs {needed}"
        )
    return target


def build(cls: type, env: Callable[[], Any], seed: int) -> Policy:
    """An instance of ``cls``, given ``env()`` and ``seed`` where its constructor names them."""
    names = _parameters(cls)
    kwargs: dict[str, Any] = {}
    if "env" in names:
        kwargs["env"] = env()
    if "seed" in names:
        kwargs["seed"] = seed
    policy: Policy = cls(**kwargs)
    return policy


def _import_module(name: str, spec: str) -> Any:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as error:
        if not _is_missing(error, name):
            raise  # the module is there, and something it imports is not
        here = os.getcwd()
        if here in sys.path:
            raise ValueError(
                f"controller={spec!r}: no module named {name!r} in the current folder "
                "or on sys.path"
            ) from None
    sys.path.append(here)  # last, so that it shadows nothing installed
    return _import_module(name, spec)


def _is_missing(error: ModuleNotFoundError, name: str) -> bool:
    """Whether the module ``name`` itself (or a package above it) is what was not found."""
    parts = name.split(".")
    return error.name in {".".join(parts[: i + 1]) for i in range(len(parts))}


def _parameters(cls: type) -> dict[str, inspect.Parameter]:
    try:
        return dict(inspect.signature(cls).parameters)
    except (TypeError, ValueError):  # a constructor written in C: built with no arguments
        return {}


def _needed_arguments(cls: type) -> list[str]:
    variadic = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    return [
        p.name
        for p in _parameters(cls).values()
        if p.default is p.empty and p.kind not in variadic and p.name not in BUILD_ARGUMENTS
    ]
