"""The pretrained PPO policies that ship with the package, by name.

Each lies in a folder of this package, ``<name>/model.zip`` beside its ``run.json`` (the task,
the filter, the env's arguments and the training record), installed as package data, so that
``agents.pretrained("track_lccbf")`` loads from any folder. ``make train MODELS_OUT=...`` trains
the same three again (see docs/ppo.md).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from lanekeep_env.core import checks

NAMES = ("center_none", "track_none", "track_lccbf")
"""``<task>_<filter it trained under>``: PPO on the ``center`` task, and on ``track`` with no
filter and under LCCBF."""


def policy_folder(name: str) -> Path:
    """The installed folder of the pretrained policy ``name``, or a ValueError naming the ones
    there are (and the nearest)."""
    if name not in NAMES:
        close = checks.nearest(str(name), NAMES)
        hint = f" (did you mean {close!r}?)" if close else ""
        raise ValueError(f"no pretrained policy {name!r}{hint}: there are {list(NAMES)}")
    folder = Path(str(resources.files(__name__) / name))
    if not (folder / "model.zip").is_file():  # an install that left the package data out
        raise FileNotFoundError(f"pretrained policy {name!r}: {folder / 'model.zip'} is missing")
    return folder


def pretrained(name: str) -> Any:
    """The pretrained policy ``name`` (one of `NAMES`), loaded with `agents.load`: it needs the
    ``rl`` extra."""
    from agents.rl.ppo import load

    return load(policy_folder(name))
